"""``python -m pbga_torch``: the ``pbga`` Hydra application."""

from pbga_torch.tasks.app import main

main()
