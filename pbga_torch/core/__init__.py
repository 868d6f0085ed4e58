"""The PBGA engine, torch only: genome (:mod:`~pbga_torch.core.genome`), settings
(:mod:`~pbga_torch.core.config`, range checks in :mod:`~pbga_torch.core.checks`),
expression and batched evaluation (:mod:`~pbga_torch.core.express`), per-output neutral
selection (:mod:`~pbga_torch.core.selection`), variation (:mod:`~pbga_torch.core.variation`),
gradient refinement (:mod:`~pbga_torch.core.refinement`), scaling by the memory's
statistics (:mod:`~pbga_torch.core.scaling`),
the short-term memory (:mod:`~pbga_torch.core.memory`), the engine
(:mod:`~pbga_torch.core.engine`), the statistics of its steps
(:mod:`~pbga_torch.core.stats`), the world model it assembles
(:mod:`~pbga_torch.core.world_model`), its ONNX export
(:mod:`~pbga_torch.core.onnx_graph`), files written whole
(:mod:`~pbga_torch.core.atomic_files`), the calibration of predicted changes
(:mod:`~pbga_torch.core.calibration`) and world models learnt from a stream of
perceptions (:mod:`~pbga_torch.core.online`)."""

from pbga_torch.core.config import DType, PBGAConfig
from pbga_torch.core.engine import PBGA, FitnessFunction
from pbga_torch.core.express import Phenotype
from pbga_torch.core.genome import Architecture, Population, pattern_name
from pbga_torch.core.memory import MemoryPolicy, ShortTermMemory
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.core.refinement import Inheritance, Refined, RefinedDraw
from pbga_torch.core.scaling import MemoryScaling, ScaledModel, Scaling
from pbga_torch.core.stats import GenerationStats
from pbga_torch.core.world_model import ChangeModel, ModuleNetwork, WorldModel, change_targets, changed

__all__ = [
    "PBGA",
    "Architecture",
    "ChangeModel",
    "DType",
    "FitnessFunction",
    "GenerationStats",
    "Inheritance",
    "MemoryPolicy",
    "MemoryScaling",
    "ModuleNetwork",
    "OnlineWorldModel",
    "PBGAConfig",
    "Phenotype",
    "Population",
    "Refined",
    "RefinedDraw",
    "ScaledModel",
    "Scaling",
    "ShortTermMemory",
    "WorldModel",
    "change_targets",
    "changed",
    "pattern_name",
]
