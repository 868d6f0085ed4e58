"""The Multilevel Darwinist Brain: what a program needs to run one on a robot and evaluate it.

- the settings (:class:`MDBConfig`, :class:`Scorer`; :mod:`~pbga_torch.mdb.config`);
- the robot's body and its environment (:class:`Body`, :data:`Satisfaction`,
  :class:`Robot`, :class:`Transition`; :mod:`~pbga_torch.mdb.body`);
- the Darwinist loop (:class:`MDB`, :class:`Iteration`; :mod:`~pbga_torch.mdb.brain`);
- its evaluation on fixed episodes beside the baselines (:func:`evaluate`,
  :class:`Evaluation`, :func:`greedy_policy`, :func:`baseline_policies`;
  :mod:`~pbga_torch.mdb.evaluation`, :mod:`~pbga_torch.mdb.policies`);
- the world model's predictions along a trajectory (:func:`trace`, :class:`Trace`;
  :mod:`~pbga_torch.mdb.world_model_trace`).

The parts these are built from stay in their modules: the strategy network
(:mod:`~pbga_torch.mdb.strategy`), the fitness functions (:mod:`~pbga_torch.mdb.fitness`),
the foreseen events and their memories (:mod:`~pbga_torch.mdb.events`), the several world
models a strategy is scored through (:mod:`~pbga_torch.mdb.ensemble`), the rollouts' start
perceptions (:mod:`~pbga_torch.mdb.starts`), the motor babbling before the loop
(:mod:`~pbga_torch.mdb.babbling`),
the evaluation episodes (:mod:`~pbga_torch.mdb.episodes`), the confidence intervals
(:mod:`~pbga_torch.mdb.intervals`) and the worker processes that play episodes side by
side (:mod:`~pbga_torch.mdb.episode_workers`).
"""

from pbga_torch.mdb.body import Body, Robot, Satisfaction, Transition
from pbga_torch.mdb.brain import MDB
from pbga_torch.mdb.config import MDBConfig, Scorer
from pbga_torch.mdb.episodes import Evaluation
from pbga_torch.mdb.evaluation import evaluate
from pbga_torch.mdb.iteration import Iteration
from pbga_torch.mdb.policies import baseline_policies, greedy_policy
from pbga_torch.mdb.world_model_trace import Trace, trace

__all__ = [
    "MDB",
    "Body",
    "Evaluation",
    "Iteration",
    "MDBConfig",
    "Robot",
    "Satisfaction",
    "Scorer",
    "Trace",
    "Transition",
    "baseline_policies",
    "evaluate",
    "greedy_policy",
    "trace",
]
