"""The suite's Hydra configs (a package, so that Hydra finds them from ``python -m benchmarks.suite``)."""
