"""pbga_torch: the statistically neutral Promoter Based Genetic Algorithm in PyTorch.

    import pbga_torch as pb
    engine = pb.PBGA(pb.Architecture(n_inputs=6, hidden=(8, 8), n_outputs=4), pb.PBGAConfig(population=400))

The top level holds what a user of the engine handles: the maximum architecture, the
settings, the short-term memory, the engine and its step's statistics, the world
models it assembles, and the world model learnt online from a stream of perceptions
(:class:`OnlineWorldModel`). The rest of the engine is importable from its submodules
(:mod:`pbga_torch.core`). Importing the package loads the engine and torch only. The
applications are subpackages imported on demand: :mod:`pbga_torch.mdb` (the Multilevel
Darwinist Brain), :mod:`pbga_torch.envs` (MuJoCo robots), :mod:`pbga_torch.data` (logged
robot runs), :mod:`pbga_torch.tracking` (TensorBoard and figures) and
:mod:`pbga_torch.tasks` (the ``pbga`` Hydra application).
"""

from importlib.metadata import PackageNotFoundError, version

from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.core.scaling import ScaledModel
from pbga_torch.core.stats import GenerationStats
from pbga_torch.core.world_model import WorldModel

try:
    __version__ = version("pbga_torch")
except PackageNotFoundError:  # run from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "PBGA",
    "Architecture",
    "GenerationStats",
    "OnlineWorldModel",
    "PBGAConfig",
    "ScaledModel",
    "ShortTermMemory",
    "WorldModel",
    "__version__",
]
