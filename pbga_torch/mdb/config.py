"""MDBConfig: the settings of the Darwinist loop, checked once when it is built."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from pbga_torch.core.checks import (
    PROBABILITY,
    WIDTHS,
    Flag,
    Integer,
    Maybe,
    OnBadData,
    OneOf,
    Real,
    check_settings,
    setting,
)
from pbga_torch.core.memory import MemoryPolicy


class Scorer(enum.StrEnum):
    """What scores the predicted perceptions of a candidate strategy."""

    satisfaction = "satisfaction"  #: the robot's satisfaction function
    internal_model = "internal_model"  #: the evolved internal model


@dataclass(frozen=True)
class MDBConfig:
    """Settings of the Darwinist loop.

    The settings from ``exploration_floor`` to ``current_start`` default to the paper's
    loop; ``mdb=foresight`` (``configs/mdb/foresight.yaml``) turns them on together, which
    was not better on average over the seeds measured (see
    docs/experiments/mdb_foresight.md).

    Attributes:
        iterations: iterations of the loop (>= 1).
        steps_per_iteration: actions (interaction periods) per iteration (>= 1).
        generations_per_iteration: generations of each of the three evolutions per
            iteration (>= 1).
        hidden: maximum hidden layers of every network, e.g. ``(8, 8)``.
        predict_change: the world models predict the change of each perception, which
            the world model adds back (:class:`~pbga_torch.core.world_model.ChangeModel`;
            the memory then holds the changes as targets); False: the next perception
            itself, as in the paper. On by default: rollouts of changes drift less, and the
            runs reach their objectives more steadily (see docs/experiments/mdb_robots.md).
        calibrate_change: with ``predict_change``, the strategies' rollouts scale each
            predicted change of a perception by the gain that the world model's predictions
            of new pairs, made before it learnt them, earned (the calibration of
            :class:`~pbga_torch.core.online.OnlineWorldModel`, decay 0.99): a change
            predicted without skill counts as none. False: the changes as predicted
            (see docs/experiments/mdb_online_world_model.md).
        memory_capacity: action-perception pairs kept in the short-term memory (>= 1);
            the satisfaction memory keeps as many.
        memory_policy: what a new pair replaces in a full memory, ``"fifo"`` or ``"diverse"``.
        surprise_threshold: forget a world that changed under the memory: when, on some
            perception, the median squared error of the current world model over the last
            ``surprise_window`` new pairs exceeds this many times its mean squared error
            over the memory, the world-model memory keeps those pairs only
            (:meth:`MDB.remember`); None never forgets. Only with ``predict_change``:
            models of the perceptions themselves are surprised by new places too. The
            default lets steady runs keep their memory and runs whose world changed forget
            it at the change (see docs/experiments/world_change.md).
        surprise_window: the new pairs that :attr:`surprise_threshold` compares (>= 2);
            it is tested only once the memory holds 5 windows of pairs.
        strategy_population: candidate strategies evolved (>= 3; the world and internal
            models take ``PBGAConfig.population``). Every candidate is rolled out through
            the world model from every start perception, which takes most of an
            iteration, so the default is smaller than the models' populations (see
            docs/experiments/speed.md and docs/experiments/mdb_diagnoses.md).
        horizon: steps a candidate strategy is rolled forward in the world model (>= 1).
            Shorter horizons score each candidate on what the one-step world model
            predicts better and take less time, but recover worse from a changed world
            (see docs/experiments/mdb_diagnoses.md).
        world_model_steps: with ``predict_change``, the world models' fitness is their
            error over this many steps of their own predictions fed back, from runs of
            consecutive pairs in the memory (>= 1; 1: the one-step error,
            :meth:`MDB.world_model_fitness`), so that they are chosen for what the
            strategies' rollouts need (see docs/experiments/mdb_diagnoses.md).
        start_perceptions: remembered perceptions each candidate starts from (>= 1).
        scorer: what scores the predicted perceptions: ``"satisfaction"`` (the robot's
            satisfaction function on the predicted observation) or ``"internal_model"``
            (the evolved internal model).
        exploration: chance of a random action at the first iteration, in [0, 1].
        exploration_decay: factor on that chance after every iteration, in [0, 1].
        exploration_floor: the chance of a random action never falls below this, in
            [0, 1] (0: it decays away, as in the paper), so that late iterations still
            meet states the strategy avoids.
        events: foresee the events the evaluation counts: event models, evolved like the
            internal models on event memories that keep the rare steps
            (:mod:`~pbga_torch.mdb.events`), give each rollout step a probability of a
            contact (always) and of an arrival (when ``Body.success`` is an event); a
            strategy is scored by its expected score over an episode of
            ``evaluation_steps``, as the evaluation scores it
            (:func:`~pbga_torch.mdb.fitness.expected_score`). False: the mean predicted
            satisfaction over the horizon, as in the paper.
        event_memory: steps kept of each kind (on which an event happened, on which it
            did not) in each event memory (>= 1).
        scored_world_models: world models a strategy is scored through (>= 1), the k-th
            taking each output from its k-th best expresser
            (:func:`~pbga_torch.mdb.ensemble.ranked_world_models`); 1: the best only, as
            in the paper.
        pessimism: a strategy's score is the mean of its scores through the
            ``scored_world_models`` less this many times their standard deviation (>= 0).
        training_episode_steps: the robot is reset (to a random pose) after this many
            steps of one training episode (>= 1), so that it meets the walls and
            obstacles of more places; None: only when the environment ends the episode.
        near_starts: the share of the start perceptions drawn from the remembered
            perceptions near something (some ``Body.proximity`` reading below
            ``near_reading``), while the memory holds any, in [0, 1]; 0: drawn uniformly.
        near_reading: a ``Body.proximity`` reading below this counts as near, in (0, 1].
        current_start: the robot's current perception is one of the start perceptions
            (of the iteration's strategy evolution; :meth:`MDB.evolve`).
        babbling_steps: motor babbling before the first iteration: this many steps of
            random unit actions, remembered as the loop remembers them, the brain evolved
            once after each babbling episode (:mod:`~pbga_torch.mdb.babbling`; >= 0;
            0: none, as in the paper). They are experience: the run lives them besides
            the ``iterations`` x ``steps_per_iteration`` steps of the loop.
        babbling_episode_steps: a babbling episode ends after this many steps, the robot
            reset to a random pose (>= 1), or earlier when the environment ends it.
        evaluation_every: evaluate the current strategy on fresh episodes after the first
            iteration, every this many iterations and after the last (>= 1).
        evaluation_episodes: episodes per evaluation (>= 1), the same start poses each time
            and for the baselines (:mod:`pbga_torch.mdb.episodes`).
        evaluation_steps: the steps every evaluation episode counts (>= 1): a collision
            ends it as a failure whose remaining steps score 0.
        evaluation_workers: processes that play the evaluation episodes, each on its own
            environment, while the brain goes on learning (>= 0; 0 plays them in the
            run's own process, in turn); the results do not depend on it
            (:class:`~pbga_torch.mdb.episode_workers.EpisodeWorkers`).
        trace_steps: steps of the final trajectory on which the world model's predictions
            are compared with the simulated perceptions (>= 2).
        bad_readings: an observation with NaN, inf or out-of-range readings: ``"skip"``
            (the pair is refused, counted and warned of, the episode reset) or
            ``"error"`` (the run stops with the reading named). Simulator faults are
            always skipped and counted.
    """

    iterations: int = setting(200, Integer(low=1))
    steps_per_iteration: int = setting(1, Integer(low=1))
    generations_per_iteration: int = setting(2, Integer(low=1))
    hidden: tuple[int, ...] = setting((8, 8), WIDTHS)
    predict_change: bool = setting(True, Flag())
    calibrate_change: bool = setting(False, Flag())
    memory_capacity: int = setting(200, Integer(low=1))
    memory_policy: MemoryPolicy = setting(MemoryPolicy.fifo, OneOf(MemoryPolicy))
    surprise_threshold: float | None = setting(10.0, Maybe(Real(1.0, low_open=True)))
    surprise_window: int = setting(10, Integer(low=2))
    strategy_population: int = setting(100, Integer(low=3))
    horizon: int = setting(16, Integer(low=1))
    world_model_steps: int = setting(1, Integer(low=1))
    start_perceptions: int = setting(16, Integer(low=1))
    scorer: Scorer = setting(Scorer.satisfaction, OneOf(Scorer))
    exploration: float = setting(0.5, PROBABILITY)
    exploration_decay: float = setting(0.98, Real(0.0, 1.0))
    exploration_floor: float = setting(0.0, PROBABILITY)
    events: bool = setting(False, Flag())
    event_memory: int = setting(50, Integer(low=1))
    scored_world_models: int = setting(1, Integer(low=1))
    pessimism: float = setting(0.0, Real(0.0))
    training_episode_steps: int | None = setting(None, Maybe(Integer(low=1)))
    near_starts: float = setting(0.0, PROBABILITY)
    near_reading: float = setting(0.3, Real(0.0, 1.0, low_open=True))
    current_start: bool = setting(False, Flag())
    babbling_steps: int = setting(0, Integer(low=0))
    babbling_episode_steps: int = setting(100, Integer(low=1))
    evaluation_every: int = setting(20, Integer(low=1))
    evaluation_episodes: int = setting(50, Integer(low=1))
    evaluation_steps: int = setting(100, Integer(low=1))
    evaluation_workers: int = setting(2, Integer(low=0))
    trace_steps: int = setting(200, Integer(low=2))
    bad_readings: OnBadData = setting(OnBadData.skip, OneOf(OnBadData))

    def __post_init__(self) -> None:
        check_settings(self)
