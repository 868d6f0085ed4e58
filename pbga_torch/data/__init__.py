"""Logged robot runs as action-perception streams (:mod:`~pbga_torch.data.streams`), and
the logs that ship with the package: ``wall-following/`` (UCI "Wall-Following Robot
Navigation Data", CC BY 4.0; its README and LICENSE are beside the files)."""
