"""``python -m benchmarks.suite``: the suite's Hydra application (:mod:`benchmarks.suite.app`)."""

from benchmarks.suite.app import main

main()
