"""The Multilevel Darwinist Brain: settings (:mod:`~pbga_torch.mdb.config`), the robot's
body (:mod:`~pbga_torch.mdb.body`), the Darwinist loop (:mod:`~pbga_torch.mdb.brain`) and
its evaluation (:mod:`~pbga_torch.mdb.evaluation`)."""

from pbga_torch.mdb.body import Body, Robot, Satisfaction, Transition, action_to_unit, unit_to_action
from pbga_torch.mdb.brain import MDB, Evolution, Iteration, Strategy, unit_actions
from pbga_torch.mdb.config import MDBConfig, Scorer
from pbga_torch.mdb.evaluation import (
    BASELINES,
    Episode,
    EpisodeWorkers,
    Evaluation,
    Policy,
    Trace,
    baseline_policies,
    evaluate,
    greedy_policy,
    trace,
)

__all__ = [
    "BASELINES",
    "MDB",
    "Body",
    "Episode",
    "EpisodeWorkers",
    "Evaluation",
    "Evolution",
    "Iteration",
    "MDBConfig",
    "Policy",
    "Robot",
    "Satisfaction",
    "Scorer",
    "Strategy",
    "Trace",
    "Transition",
    "action_to_unit",
    "baseline_policies",
    "evaluate",
    "greedy_policy",
    "trace",
    "unit_actions",
    "unit_to_action",
]
