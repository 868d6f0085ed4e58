"""The Multilevel Darwinist Brain: the Darwinist loop of world, internal and strategy models.

At each iteration the *current strategy* acts on the environment; each new sensing gives
an *action-perception pair* that goes into the short-term memory. The memory is the
fitness of two concurrent PBGA evolutions:

- **world models**: (perception, action) -> next perception, the library's online world
  model (:class:`~pbga_torch.core.online.OnlineWorldModel`: its engine and short-term
  memory, the brain evolving the engine on its own fitness);
- **internal models**: (next perception, action) -> the robot's satisfaction there (the
  action is an input because a robot may feel its own motion, as Pioneer's speeds).

The current world model then scores candidate **strategies** (perception -> action, a
third PBGA population) by rolling them forward from remembered perceptions, and the best
one becomes the current strategy. A strategy has one score, so the strategies are selected
in one process (``PBGAConfig.selection="single_objective"``), not per action. Populations
persist across iterations.

With ``MDBConfig.events``, event models (:mod:`~pbga_torch.mdb.events`), evolved on
their own event memories, foresee the contacts and arrivals that end an evaluation episode,
and the strategies are scored by their expected score over such an episode; with
``scored_world_models`` > 1 they are scored through several world models of the population
(:mod:`~pbga_torch.mdb.ensemble`), pessimistically.

A strategy is :class:`~pbga_torch.mdb.strategy.Strategy`; the fitness functions of the
world models and the strategies are :mod:`~pbga_torch.mdb.fitness`'s; what an iteration
returns is :class:`~pbga_torch.mdb.iteration.Iteration`.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from pbga_torch.core.calibration import ChangeCalibration
from pbga_torch.core.config import PBGAConfig, Selection
from pbga_torch.core.engine import PBGA, FitnessFunction
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.core.world_model import ChangeModel, WorldModel, changed
from pbga_torch.mdb.body import Body, Robot, Transition
from pbga_torch.mdb.config import MDBConfig, Scorer
from pbga_torch.mdb.ensemble import ranked_world_models
from pbga_torch.mdb.events import Event, EventMemory, calibrated, event_fitness
from pbga_torch.mdb.fitness import (
    Foresight,
    Model,
    calibrated_world,
    multi_step_fitness,
    rollout_satisfaction,
    step_score,
    strategy_fitness,
)
from pbga_torch.mdb.iteration import Evolution, Iteration
from pbga_torch.mdb.starts import start_perceptions
from pbga_torch.mdb.strategy import Strategy

log = logging.getLogger(__name__)

#: Steps tried per ``steps_per_iteration`` before an iteration gives up on finding a
#: usable pair (every step a simulator fault or a bad reading).
MAX_STEP_ATTEMPTS = 10
#: The surprise is tested once the memory holds this many ``surprise_window`` of pairs.
SURPRISE_MEMORY_WINDOWS = 5
#: A world model's memory error counts as at least this (an RMSE of 0.001 on [0, 1]
#: perceptions) when the surprise is compared with it, so that a perception it predicts
#: exactly does not make every rounding error a surprise.
SURPRISE_FLOOR = 1e-6


class MDB:
    """The Multilevel Darwinist Brain of one robot.

    Args:
        body: what the brain knows of the robot.
        obs_dim: width of the robot's observation.
        config: the loop's settings.
        pbga: settings of each of the three PBGA engines. The ``pbga`` app passes
            ``PBGAConfig.online()`` (``configs/pbga/online.yaml``), evolution alone
            (``refinement_steps=0``): the offline set's gradient refinement fits a small online memory closely
            enough that, with ``surprise_threshold``, unchanged surroundings look like a
            changed world (see docs/experiments/world_change.md).
        seed: seed of the engines' and the brain's generators.
        device: where the populations and memories live.
    """

    def __init__(
        self,
        body: Body,
        obs_dim: int,
        config: MDBConfig,
        pbga: PBGAConfig,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        self.body, self.obs_dim, self.config = body, obs_dim, config
        self.device = torch.device(device)
        n_p, n_a = body.n_perceptions, body.n_actions
        seeds = np.random.SeedSequence(seed).generate_state(4 + len(Event)).tolist()
        #: the world models' online learner: (perception, unit action) [n_p + n_a] -> next
        #: perception [n_p], its memory holding the changes with ``predict_change``, its
        #: calibration learnt with ``calibrate_change``
        self.online_world_model = OnlineWorldModel(
            n_p,
            n_a,
            hidden=config.hidden,
            config=pbga,
            memory_capacity=config.memory_capacity,
            memory_policy=config.memory_policy,
            predict_change=config.predict_change,
            calibrate=config.calibrate_change,
            # what evolve() does: it steps the engine itself, on the world-model fitness
            generations_per_pair=config.generations_per_iteration,
            seed=seeds[0],
            device=self.device,
        )
        self.internal_models = PBGA(Architecture(n_p + n_a, config.hidden, 1), pbga, seeds[1], self.device)
        # A strategy has one score, however many actions it expresses: one selection process.
        single = dataclasses.replace(pbga, selection=Selection.single_objective, population=config.strategy_population)
        self.strategies = PBGA(Architecture(n_p, config.hidden, n_a), single, seeds[2], self.device)
        dtype = pbga.torch_dtype
        #: (next perception, unit action) [n_p + n_a] -> satisfaction [1]
        self.satisfaction_memory = ShortTermMemory(
            config.memory_capacity, n_p + n_a, 1, config.memory_policy, self.device, dtype
        )
        #: the events foreseen: a contact, and an arrival where the success is an event
        self.events = [e for e in Event if config.events and (e == Event.contact or body.arrives)]
        #: per event, its event models ``(perception, unit action) -> probability [1]``
        self.event_models = {
            e: PBGA(Architecture(n_p + n_a, config.hidden, 1), pbga, seeds[4 + k], self.device)
            for k, e in enumerate(Event)
            if e in self.events
        }
        #: per event, the steps on which it happened and did not
        self.event_memories = {e: EventMemory(config.event_memory, n_p + n_a, self.device, dtype) for e in self.events}
        self.generator = torch.Generator(self.device).manual_seed(seeds[3])
        #: the current strategy; None until the first strategy evolution
        self.strategy: Strategy | None = None
        self.iterations = 0
        #: transitions refused: simulator faults, and observations with bad readings
        self.faults = 0
        self.bad_readings = 0
        #: collisions lived through (stored as pairs whose satisfaction is 0)
        self.collisions = 0
        #: ``[n_p]`` squared errors of the world model on the newest pairs, as they came
        #: (at most ``surprise_window``; see :meth:`remember`)
        self.surprises: list[torch.Tensor] = []
        #: times the world-model memory forgot a world that had changed
        self.forgettings = 0
        self._surprise_basis: tuple[Callable[[torch.Tensor], torch.Tensor], torch.Tensor] | None = None
        #: the world model of the last evolution (None after a load: assembled again)
        self._current_model: WorldModel | ChangeModel | None = None

    @property
    def world_models(self) -> PBGA:
        """The world-model population's engine (:attr:`online_world_model`'s)."""
        return self.online_world_model.engine

    @property
    def memory(self) -> ShortTermMemory:
        """The short-term memory of action-perception pairs: (perception, unit action)
        ``[n_p + n_a]`` -> next perception ``[n_p]`` (its change with ``predict_change``),
        :attr:`online_world_model`'s."""
        return self.online_world_model.memory

    def state_dict(self) -> dict[str, Any]:
        """Everything to resume the brain exactly: the three engines (populations, errors,
        generators), both memories, the world models' calibration, the brain's generator,
        the current strategy and the iteration count."""
        calibration = self.online_world_model.calibration
        return {
            "world_models": self.world_models.state_dict(),
            "world_model_calibration": None if calibration is None else calibration.state_dict(),
            "internal_models": self.internal_models.state_dict(),
            "strategies": self.strategies.state_dict(),
            "event_models": {str(e): engine.state_dict() for e, engine in self.event_models.items()},
            "event_memories": {str(e): memory.state_dict() for e, memory in self.event_memories.items()},
            "memory": self.memory.state_dict(),
            "satisfaction_memory": self.satisfaction_memory.state_dict(),
            "generator": self.generator.get_state(),
            "strategy": None if self.strategy is None else self.strategy.individual,
            "iterations": self.iterations,
            "faults": self.faults,
            "bad_readings": self.bad_readings,
            "collisions": self.collisions,
            "surprises": [error.clone() for error in self.surprises],
            "forgettings": self.forgettings,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore :meth:`state_dict` into a brain built with the same settings; the
        engines that step on the memories stay attached to the brain's own.

        Raises:
            ValueError: naming the engine and what differs (e.g. a state saved with another
                ``mdb.strategy_population``), or the entries a state of another version of
                the brain lacks; the brain is left as it was.
        """
        before = self.state_dict()
        missing = sorted(set(before) - set(state))
        if missing:
            raise ValueError(f"the saved brain state has no {', '.join(missing)}: it was saved by another version")
        try:
            self._load(state)
        except ValueError:
            self._load(before)
            raise

    def _load(self, state: dict[str, Any]) -> None:
        calibration = state["world_model_calibration"]
        if (calibration is None) != (self.online_world_model.calibration is None):
            raise ValueError(
                f"the saved world models are {'not ' if calibration is None else ''}calibrated, this brain's "
                f"mdb.calibrate_change is {self.online_world_model.calibration is not None}"
            )
        self.memory.load_state_dict(state["memory"])
        self.satisfaction_memory.load_state_dict(state["satisfaction_memory"])
        for name, setting in (
            ("world_models", "pbga.population"),
            ("internal_models", "pbga.population"),
            ("strategies", "mdb.strategy_population"),
        ):
            engine, saved = getattr(self, name), len(state[name]["genes"])
            what = name.replace("_", " ")
            if saved != engine.config.population:
                raise ValueError(f"the saved {what} are {saved}, this brain's {setting} is {engine.config.population}")
            try:
                engine.load_state_dict(state[name])
            except ValueError as error:
                raise ValueError(f"the saved {what} do not fit this brain: {error}") from error
        if set(state["event_models"]) != {str(e) for e in self.events}:
            raise ValueError(
                f"the saved event models are of {sorted(state['event_models'])}, this brain foresees "
                f"{sorted(str(e) for e in self.events)} (mdb.events)"
            )
        for event in self.events:
            self.event_memories[event].load_state_dict(state["event_memories"][str(event)])
            try:
                self.event_models[event].load_state_dict(state["event_models"][str(event)])
            except ValueError as error:
                raise ValueError(f"the saved {event} models do not fit this brain: {error}") from error
        self.world_models.memory, self.internal_models.memory = self.memory, self.satisfaction_memory
        if calibration is not None:
            self.online_world_model.calibration = ChangeCalibration.from_state(calibration, self.memory.targets)
        self.generator.set_state(state["generator"])
        individual = state["strategy"]
        self.strategy = None if individual is None else Strategy(self.strategies.population, individual)
        self.iterations = int(state["iterations"])
        self.faults, self.bad_readings = int(state["faults"]), int(state["bad_readings"])
        self.collisions = int(state["collisions"])
        self.surprises = [error.to(self.device) for error in state["surprises"]]
        self.forgettings = int(state["forgettings"])
        self._surprise_basis, self._current_model = None, None

    @property
    def exploration(self) -> float:
        """The chance of a random action now (never below ``exploration_floor``)."""
        decayed = self.config.exploration * self.config.exploration_decay**self.iterations
        return max(decayed, self.config.exploration_floor)

    def world_model(self) -> WorldModel | ChangeModel:
        """The current world model, ``(perception, unit action) [B, n_p + n_a] -> next
        perception [B, n_p]``: the world-model population's best expresser of each output,
        through a :class:`ChangeModel` with ``predict_change``."""
        model = self.world_models.world_model()
        return ChangeModel(model, list(range(self.body.n_perceptions))) if self.config.predict_change else model

    def next_perceptions(self) -> torch.Tensor:
        """``[len(memory), n_p]`` the next perceptions of the pairs in the memory (the
        targets, or with ``predict_change`` the perceptions the stored changes lead to)."""
        targets = self.memory.targets
        if not self.config.predict_change:
            return targets
        return changed(self.memory.inputs[:, : self.body.n_perceptions], targets)

    def act(self, perception: np.ndarray, explore: bool = True) -> np.ndarray:
        """The unit action ``[n_actions]`` for ``perception`` ``[n_p]``: random with the
        exploration chance (and always before the first strategy), else the current strategy's."""
        exploring = explore and float(torch.rand(1, generator=self.generator, device=self.device)) < self.exploration
        if self.strategy is None or exploring:
            unit = torch.rand(self.body.n_actions, generator=self.generator, device=self.device)
            return unit.cpu().numpy().astype(np.float64)
        return self.strategy.act(perception, self.memory.inputs.dtype)

    def remember(self, transition: Transition) -> None:
        """Store a transition's action-perception pair (the next perception continued
        across the wrap of circular entries, see :meth:`Body.continued`) and its
        satisfaction pair. A simulator fault or a bad reading is counted and warned of,
        and nothing is stored (with ``bad_readings="error"``, a bad reading raises).

        Before a pair is stored, the current world model's squared error on it is kept
        (:attr:`surprises`). When the median of the last ``surprise_window`` of them
        exceeds ``surprise_threshold`` times the model's mean squared error over the
        memory on some perception, the world has changed under the memory: it forgets
        every pair but those (:attr:`forgettings` counts it), and the world models go on
        evolving on what the world is now. Persistent surprises, not one odd pair: a
        collision or a reset is one pair of ten. Only for world models that predict the
        change (``predict_change``): a model of the perceptions themselves is surprised by
        a place it has not been as much as by a changed world.

        Raises:
            ValueError: on a bad reading with ``MDBConfig.bad_readings="error"``.
        """
        if transition.fault is not None:
            self.faults += 1
            log.warning("iteration %d: %s; episode reset, no pair stored", self.iterations + 1, transition.fault)
            return
        if transition.bad_reading is not None:
            if self.config.bad_readings == "error":
                raise ValueError(f"iteration {self.iterations + 1}: {transition.bad_reading} (mdb.bad_readings=error)")
            self.bad_readings += 1
            log.warning("iteration %d: %s; episode reset, no pair stored", self.iterations + 1, transition.bad_reading)
            return
        self.collisions += transition.collision
        action = transition.unit_action
        following = self.body.continued(transition.perception, transition.next_perception)
        inputs, targets = self.online_world_model.stored_pair(transition.perception, action, following)
        happened = {Event.contact: transition.collision, Event.arrival: transition.success}
        for event, memory in self.event_memories.items():
            memory.add(inputs, happened[event])
        self._notice_surprise(inputs, targets)
        self.online_world_model.remember_pair(transition.perception, action, following)
        self.satisfaction_memory.add(
            torch.as_tensor(np.concatenate([transition.next_perception, action])),
            torch.tensor([transition.satisfaction]),
        )

    def _notice_surprise(self, inputs: torch.Tensor, targets: torch.Tensor) -> None:
        """Keep the world model's error on a new pair (``inputs [n_p + n_a]``, ``targets
        [n_p]`` as the memory stores them), and forget a changed world (:meth:`remember`)."""
        threshold, window = self.config.surprise_threshold, self.config.surprise_window
        if threshold is None or not self.config.predict_change or self.world_models.errors is None:
            return
        if self._surprise_basis is None:  # once per evolution: the model and its memory error
            current = self._current_model if self._current_model is not None else self.world_model()
            model = current.model  # the network of the changes, in the memory's terms
            with torch.no_grad():
                reference = (model(self.memory.inputs) - self.memory.targets).square().mean(0)
            self._surprise_basis = (model, reference)
        model, reference = self._surprise_basis
        with torch.no_grad():
            error = (model(inputs.to(self.memory.inputs)[None]) - targets.to(self.memory.targets)[None]).square()[0]
        self.surprises = [*self.surprises[1 - window :], error]
        if len(self.surprises) < window or len(self.memory) < SURPRISE_MEMORY_WINDOWS * window:
            return
        ratio = torch.stack(self.surprises).median(0).values / reference.clamp(min=SURPRISE_FLOOR)
        if bool((ratio > threshold).any()):
            worst = int(ratio.argmax())
            log.info(
                "iteration %d: the world model's median error on the last %d pairs is %.0fx its error over the "
                "memory (perception %d): the world changed, the world-model memory forgets all other %d pairs",
                self.iterations + 1,
                window,
                float(ratio[worst]),
                worst,
                len(self.memory) - (window - 1),
            )
            self.memory.keep_newest(window - 1)  # and this pair, stored next
            self.forgettings += 1
            self.surprises = []
            self._surprise_basis = None

    def evolve(self, current: np.ndarray | None = None) -> Evolution:
        """``generations_per_iteration`` generations of world models and internal models on
        the memories (and of event models on the event memories that hold steps of both
        kinds), then of strategies on the current models, ``current`` ``[n_p]`` (the
        robot's perception) among their start perceptions with ``current_start``; sets
        :attr:`strategy`."""
        generations = self.config.generations_per_iteration
        seconds = dict.fromkeys(("world_models", "internal_models", "event_models", "assembly", "strategies"), 0.0)
        clock = time.perf_counter()

        def lap(part: str) -> None:
            nonlocal clock
            now = time.perf_counter()
            seconds[part] += now - clock
            clock = now

        with torch.no_grad():
            world_fitness = self.world_model_fitness()
            for _ in range(generations):
                world = self.world_models.step(world_fitness)
                lap("world_models")
                internal = self.internal_models.step(self.satisfaction_memory)
                lap("internal_models")
                for event, engine in self.event_models.items():
                    if self.event_memories[event].ready:
                        engine.step(event_fitness(self.event_memories[event]))
                lap("event_models")
            model = self.world_model()
            self._surprise_basis, self._current_model = None, model
            fitness = self.strategy_fitness(model, current)
            lap("assembly")
            for _ in range(generations):
                strategy = self.strategies.step(fitness)
            errors = self.strategies.errors.min(1).values
            best = int(errors.argmin())
        self.strategy = Strategy(self.strategies.population, best)
        lap("strategies")
        return Evolution(world, internal, strategy, 1.0 - float(errors[best]), model, seconds)

    def world_model_fitness(self) -> ShortTermMemory | FitnessFunction:
        """The world models' fitness: the memory (their one-step errors), or with
        ``world_model_steps`` k > 1 (and ``predict_change``) their error over k steps of
        their own predictions fed back, from the runs of k consecutive pairs in the memory
        (:func:`~pbga_torch.mdb.fitness.multi_step_fitness`)."""
        if not self.config.predict_change:
            return self.memory
        return multi_step_fitness(self.memory, self.body.n_perceptions, self.config.world_model_steps)

    def strategy_fitness(
        self, world_model: WorldModel | ChangeModel, current: np.ndarray | None = None
    ) -> FitnessFunction:
        """The strategies' fitness for this iteration: each candidate is rolled ``horizon``
        steps through ``world_model`` (and the next ``scored_world_models`` - 1 ranked
        world models, :func:`~pbga_torch.mdb.ensemble.ranked_world_models`) from the same
        ``start_perceptions``, drawn now (:func:`~pbga_torch.mdb.starts.start_perceptions`,
        ``current`` ``[n_p]`` among them with ``current_start``); its error, on each action
        it expresses, is 1 - its pessimistic score (each world model's changes calibrated
        with ``calibrate_change``, :func:`~pbga_torch.mdb.fitness.calibrated_world`): the
        mean predicted satisfaction
        (scored by the internal-model population's current model with
        ``scorer="internal_model"``), or with ``events`` the expected score with the
        foreseen events (:func:`~pbga_torch.mdb.fitness.strategy_fitness`).

        Returns:
            ``fitness(phenotype, output_patterns) -> errors [P, n_actions]``.
        """
        worlds = self.scored_worlds(world_model)
        internal = self.internal_models.world_model().batched() if self.config.scorer == Scorer.internal_model else None
        starts = start_perceptions(
            self.memory.inputs[:, : self.body.n_perceptions], self.body, self.config, self.generator, current
        )
        score = step_score(self.config.scorer, self.body, self.obs_dim, internal)
        return strategy_fitness(
            starts, self.body.n_actions, worlds, score, self.config.horizon, self.foresight(), self.config.pessimism
        )

    def scored_worlds(self, world_model: WorldModel | ChangeModel) -> list[Model]:
        """The batched world models a strategy is scored through: ``world_model``, then the
        next ``scored_world_models`` - 1 ranked world models
        (:func:`~pbga_torch.mdb.ensemble.ranked_world_models`), each through a
        :class:`ChangeModel` with ``predict_change`` and its changes calibrated with
        ``calibrate_change`` (:func:`~pbga_torch.mdb.fitness.calibrated_world`)."""
        worlds = [world_model.batched()]  # the same function, faster
        if self.config.scored_world_models > 1:
            n_p = self.body.n_perceptions
            for ranked in ranked_world_models(self.world_models, self.config.scored_world_models)[1:]:
                model = ChangeModel(ranked, list(range(n_p))) if self.config.predict_change else ranked
                worlds.append(model.batched())
        if (calibration := self.online_world_model.calibration) is not None:
            gain = calibration.gain
            worlds = [calibrated_world(world, gain) for world in worlds]
        return worlds

    def foresight(self) -> Foresight | None:
        """The events the strategies' rollouts count: each foreseen event's current event
        model, once it has been evolved, calibrated to the event's odds
        (:func:`~pbga_torch.mdb.events.calibrated`); None without ``events``."""
        if not self.config.events:
            return None
        models: dict[str, Model] = {}
        for event, engine in self.event_models.items():
            if engine.errors is not None:
                model = engine.world_model()
                batched = model.batched() if isinstance(model, WorldModel) else model
                models[str(event)] = calibrated(batched, self.event_memories[event].odds)
        return Foresight(self.config.evaluation_steps, **models)

    def rollout_satisfaction(
        self,
        policy: Callable[[torch.Tensor], torch.Tensor],
        starts: torch.Tensor,
        world_model: Callable[[torch.Tensor], torch.Tensor],
        internal_model: Callable[[torch.Tensor], torch.Tensor] | None,
    ) -> torch.Tensor:
        """The satisfaction ``policy`` (perceptions ``[N, n_p]`` -> unit actions
        ``[N, n_a]``) is predicted to earn from each of ``starts`` ``[N, n_p]``, summed over
        ``horizon`` steps of ``world_model``, each step scored as ``mdb.scorer`` says (the
        satisfaction function, or ``internal_model``, which may be None with the former); ``[N]``."""
        score = step_score(self.config.scorer, self.body, self.obs_dim, internal_model)
        return rollout_satisfaction(policy, starts, world_model, score, self.config.horizon)

    def iterate(self, robot: Robot) -> Iteration:
        """One iteration: act ``steps_per_iteration`` times, remember, evolve."""
        start = time.perf_counter()
        exploration = self.exploration
        transitions = []
        # Refused transitions do not count; an empty memory cannot be evolved on.
        attempts = 0
        while sum(t.usable for t in transitions) < self.config.steps_per_iteration or len(self.memory) == 0:
            if attempts == MAX_STEP_ATTEMPTS * self.config.steps_per_iteration:
                raise RuntimeError(
                    f"iteration {self.iterations + 1}: no usable action-perception pair in {attempts} steps "
                    f"({transitions[-1].fault or transitions[-1].bad_reading})"
                )
            transition = robot.step(self.act(robot.perception))
            self.remember(transition)
            transitions.append(transition)
            attempts += 1
        evolving = time.perf_counter()
        evolution = self.evolve(robot.perception)
        end = time.perf_counter()
        self.iterations += 1
        return Iteration(
            self.iterations,
            transitions,
            evolution,
            exploration,
            end - start,
            end - evolving,
            robot.period * len(transitions),
        )
