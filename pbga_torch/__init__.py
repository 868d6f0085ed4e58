"""pbga_torch: the statistically neutral Promoter Based Genetic Algorithm in PyTorch.

    import pbga_torch as pb
    engine = pb.PBGA(pb.Architecture(n_inputs=6, hidden=(8, 8), n_outputs=4), pb.PBGAConfig(population=400))

Importing the package loads the engine (:mod:`pbga_torch.core`) and torch only. The
applications are subpackages imported on demand: :mod:`pbga_torch.mdb` (the Multilevel
Darwinist Brain), :mod:`pbga_torch.envs` (MuJoCo robots), :mod:`pbga_torch.data` (logged
robot runs), :mod:`pbga_torch.tracking` (TensorBoard and figures) and
:mod:`pbga_torch.tasks` (the ``pbga`` Hydra application).
"""

from importlib.metadata import PackageNotFoundError, version

from pbga_torch import core
from pbga_torch.core import *  # noqa: F403  (the engine's public names are the package's)

try:
    __version__ = version("pbga_torch")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [*core.__all__, "__version__"]
