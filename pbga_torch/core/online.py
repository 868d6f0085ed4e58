"""OnlineWorldModel: a world model learnt from a stream of perceptions (and actions), one
time step at a time, as the ``pbga`` app's replay learns one (``task=replay``).

Each new pair, ``(perception, action)`` at t and the perception at t + 1, is stored in a
:class:`~pbga_torch.core.memory.ShortTermMemory` as the change of the perception
(:func:`~pbga_torch.core.world_model.change_targets`), and a PBGA engine runs a few
generations on that memory. A prediction is the current perception plus the change the
assembled model predicts, scaled per perception by a
:class:`~pbga_torch.core.calibration.ChangeCalibration` learnt from the pairs the model
predicted before it learnt them: a model whose changes carry nothing predicts as
persistence (next perception = current one). The defaults are the app's online settings
(``configs/task/replay.yaml`` and ``configs/pbga/online.yaml``); see
docs/experiments/online_world_model.md for what they give on the shipped logs.

A learner that evolves on its own schedule and fitness, as the MDB's world models do
(:class:`~pbga_torch.mdb.brain.MDB`), stores its pairs with
:meth:`OnlineWorldModel.remember_pair` and steps :attr:`OnlineWorldModel.engine` itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch

from pbga_torch.core.calibration import ChangeCalibration
from pbga_torch.core.checks import WIDTHS, Flag, Integer, Interval, OneOf, Real
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.engine import PBGA
from pbga_torch.core.genome import Architecture
from pbga_torch.core.memory import MemoryPolicy, ShortTermMemory
from pbga_torch.core.world_model import WorldModel, change_targets, changed

#: The engine settings of the app's online world models (``pbga=online`` with the replay's
#: population and mutation scale, ``configs/task/replay.yaml``).
ONLINE_ENGINE = PBGAConfig.online(population=100, mutation_scale=0.1)


class OnlineWorldModel:
    """A world model ``(perception, action) -> next perception`` learnt online.

    Feed it the stream with :meth:`observe` (one time step per call) or with
    :meth:`observe_pair` (one pair per call, for pairs that do not follow each other),
    and ask :meth:`predict` for the next perception. Perceptions and actions are given
    and predicted in the user's units, mapped to [0, 1] (the range of a PBGA unit) by
    ``perception_range`` and ``action_ranges``; the memory, the engine's errors and
    :attr:`model` work in those [0, 1] units.

    Args:
        n_perceptions: width of a perception (>= 1).
        n_actions: width of an action (>= 0; 0: a stream of perceptions alone).
        hidden: the maximum hidden layers of the world model, e.g. ``(8, 8)``.
        config: the engine's settings (:data:`ONLINE_ENGINE` if None).
        generations_per_pair: engine generations after each new pair (>= 1).
        memory_capacity: pairs the short-term memory keeps (>= 1).
        memory_policy: its replacement policy (:class:`~pbga_torch.core.memory.MemoryPolicy`).
        predict_change: the memory holds the change of the perception and the model
            predicts it (the app's default); False: the next perception itself, uncalibrated.
        calibrate: with ``predict_change``, scale the predicted change per perception by
            the gain its earlier predictions of new pairs earned (0 until then, at most 1).
        calibration_decay: the weight of a pair one step older in those gains, in (0, 1].
        perception_range: ``(low, high)`` of every perception, mapped to [0, 1].
        action_ranges: ``(low, high)`` of each action, mapped to [0, 1] (None: [0, 1] each).
        seed: seed of the engine's random generator.
        device: where the engine and the memory live.
    """

    def __init__(
        self,
        n_perceptions: int,
        n_actions: int = 0,
        *,
        hidden: Sequence[int] = (8, 8),
        config: PBGAConfig | None = None,
        generations_per_pair: int = 3,
        memory_capacity: int = 200,
        memory_policy: MemoryPolicy | str = MemoryPolicy.fifo,
        predict_change: bool = True,
        calibrate: bool = True,
        calibration_decay: float = 0.99,
        perception_range: tuple[float, float] = (0.0, 1.0),
        action_ranges: Sequence[tuple[float, float]] | None = None,
        seed: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        name = type(self).__name__
        self.n_perceptions = Integer(low=1).check(f"{name}.n_perceptions", n_perceptions)
        self.n_actions = Integer(low=0).check(f"{name}.n_actions", n_actions)
        self.generations_per_pair = Integer(low=1).check(f"{name}.generations_per_pair", generations_per_pair)
        self.predict_change = Flag().check(f"{name}.predict_change", predict_change)
        calibrate = Flag().check(f"{name}.calibrate", calibrate)
        decay = Real(0.0, 1.0, low_open=True).check(f"{name}.calibration_decay", calibration_decay)
        low, high = Interval().check(f"{name}.perception_range", perception_range)
        if action_ranges is None:
            action_ranges = [(0.0, 1.0)] * self.n_actions
        if len(action_ranges) != self.n_actions:
            raise ValueError(
                f"{name}.action_ranges must hold one (low, high) per action ({self.n_actions}), got {action_ranges!r}"
            )
        actions = [Interval().check(f"{name}.action_ranges[{i}]", r) for i, r in enumerate(action_ranges)]
        arch = Architecture(
            n_inputs=self.n_perceptions + self.n_actions,
            hidden=WIDTHS.check(f"{name}.hidden", hidden),
            n_outputs=self.n_perceptions,
        )
        self.engine = PBGA(arch, ONLINE_ENGINE if config is None else config, seed, device)
        dtype = self.engine.config.torch_dtype
        self.memory = ShortTermMemory(
            Integer(low=1).check(f"{name}.memory_capacity", memory_capacity),
            arch.n_inputs,
            arch.n_outputs,
            OneOf(MemoryPolicy).check(f"{name}.memory_policy", memory_policy),
            self.engine.device,
            dtype,
        )
        #: the gains on the predicted changes (None without ``calibrate`` or ``predict_change``)
        self.calibration = (
            ChangeCalibration.start(self.n_perceptions, decay, self.engine.device, dtype)
            if calibrate and self.predict_change
            else None
        )
        ranges = [(low, high)] * self.n_perceptions + actions
        #: ``[n_perceptions + n_actions]`` the low end and the width of each input's range
        self.low = torch.tensor([r[0] for r in ranges], dtype=torch.float64)
        self.width = torch.tensor([r[1] - r[0] for r in ranges], dtype=torch.float64)
        self._previous: torch.Tensor | None = None  # [n_inputs] scaled: the last observe()'s
        self._model: WorldModel | None = None
        self._assembled_at = -1  # the engine generation _model was assembled at

    @property
    def model(self) -> WorldModel | None:
        """The world model of the last generation, in [0, 1] units (of the change with
        ``predict_change``), uncalibrated; None before the first pair."""
        if self.engine.errors is None:
            return None
        if self._assembled_at != self.engine.generation:
            self._model, self._assembled_at = self.engine.world_model(), self.engine.generation
        return self._model

    def observe(self, perception: torch.Tensor, action: torch.Tensor | None = None) -> None:
        """One time step of the stream: ``perception [n_perceptions]`` now, and the
        ``action [n_actions]`` taken from it (None without actions). From the second call
        on, the pair (the previous call's perception and action, this perception) is
        learnt (:meth:`observe_pair`)."""
        inputs = self._scaled(perception, action)
        if self._previous is not None:
            self._remember(self._previous, inputs[: self.n_perceptions])
            for _ in range(self.generations_per_pair):
                self.engine.step(self.memory)
        self._previous = inputs

    def observe_pair(self, perception: torch.Tensor, action: torch.Tensor | None, following: torch.Tensor) -> None:
        """Learn one pair: ``perception [n_perceptions]`` and ``action [n_actions]`` (None
        without actions) at t, ``following [n_perceptions]`` the perception at t + 1.

        The model's prediction of the pair, made before it learns it, first trains the
        calibration; then the pair is stored and the engine runs
        ``generations_per_pair`` generations on the memory."""
        self.remember_pair(perception, action, following)
        for _ in range(self.generations_per_pair):
            self.engine.step(self.memory)

    def remember_pair(self, perception: torch.Tensor, action: torch.Tensor | None, following: torch.Tensor) -> None:
        """:meth:`observe_pair` without the generations: the model's prediction of the
        pair trains the calibration and the pair is stored, for a learner that steps
        :attr:`engine` on its own schedule and fitness (the MDB's world models)."""
        self._remember(self._scaled(perception, action), self._scaled(following, None, self.n_perceptions))

    def stored_pair(
        self, perception: torch.Tensor, action: torch.Tensor | None, following: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The pair as :meth:`remember_pair` stores it in the memory: ``perception
        [n_perceptions]``, ``action [n_actions]`` (None without actions) and ``following
        [n_perceptions]`` in the user's units -> ``inputs [n_perceptions + n_actions]`` in
        [0, 1] units and ``targets [n_perceptions]``: the change targets with
        ``predict_change`` (:func:`~pbga_torch.core.world_model.change_targets`), else the
        next perception."""
        inputs = self._scaled(perception, action)
        return inputs, self._targets(inputs, self._scaled(following, None, self.n_perceptions))

    def predict(self, perception: torch.Tensor, action: torch.Tensor | None = None) -> torch.Tensor:
        """The next perception, calibrated: ``perception [n_perceptions]`` or ``[B,
        n_perceptions]`` and ``action [n_actions]`` or ``[B, n_actions]`` -> the same
        shape as ``perception``, in its units. Before the first pair, the perception itself.
        """
        inputs = self._scaled(perception, action)
        single = inputs.dim() == 1
        inputs = inputs[None] if single else inputs
        predicted = self._predicted(inputs)
        result = predicted * self.width[: self.n_perceptions].to(predicted) + self.low[: self.n_perceptions].to(
            predicted
        )
        return result[0] if single else result

    def predict_scaled(self, inputs: torch.Tensor) -> torch.Tensor:
        """:meth:`predict` in [0, 1] units: ``inputs [B, n_perceptions + n_actions] ->
        [B, n_perceptions]``, the perception and action already mapped to [0, 1]."""
        return self._predicted(inputs.to(device=self.memory.inputs.device, dtype=self.memory.inputs.dtype))

    def state_dict(self) -> dict[str, Any]:
        """All it has learnt, as tensors and plain values (for ``torch.save``): the
        engine's state, the memory, the calibration's sums and the last observed step."""
        return {
            "engine": self.engine.state_dict(),
            "memory": self.memory.state_dict(),
            "calibration": None if self.calibration is None else self.calibration.state_dict(),
            "previous": None if self._previous is None else self._previous.clone(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`state_dict` of a model built with the same settings.

        Raises:
            ValueError: when the state's calibration or memory does not match this model's
                settings (nothing is changed then).
        """
        if (state["calibration"] is None) != (self.calibration is None):
            raise ValueError(
                f"{type(self).__name__}: the state was saved {'with' if self.calibration is None else 'without'} "
                f"a calibration, this model is built {'without' if self.calibration is None else 'with'} one"
            )
        mine = self.memory
        saved = state["calibration"]
        calibration = None if saved is None else ChangeCalibration.from_state(saved, mine.targets)
        memory = ShortTermMemory(
            mine.capacity, mine.n_inputs, mine.n_outputs, mine.policy, mine.inputs.device, mine.inputs.dtype
        )
        memory.load_state_dict(state["memory"])
        self.engine.load_state_dict(state["engine"])
        self.memory = self.engine.memory = memory
        if calibration is not None:
            self.calibration = calibration
        self._previous = None if state["previous"] is None else state["previous"].clone()
        self._assembled_at = -1

    def _scaled(self, values: torch.Tensor, action: torch.Tensor | None, width: int | None = None) -> torch.Tensor:
        """``values`` (a perception, with ``action`` after it unless None) mapped to
        [0, 1] on the memory's device and dtype; checks the widths."""
        name = type(self).__name__
        values = torch.as_tensor(values)
        parts = [values]
        if width is None:
            if self.n_actions and action is None:
                raise ValueError(f"{name}: an action of {self.n_actions} values is needed with each perception")
            if action is not None:
                if not self.n_actions:
                    raise ValueError(f"{name} was built with n_actions=0: give no action")
                parts.append(torch.as_tensor(action).to(values.device))
            width = self.n_perceptions + self.n_actions
        if any(p.dim() not in (1, 2) or p.dim() != values.dim() for p in parts):
            raise ValueError(f"{name}: perception and action must both be [n] or both [B, n]")
        inputs = torch.cat(parts, -1).double()
        if inputs.shape[-1] != width:
            shapes = [list(p.shape) for p in parts]
            raise ValueError(
                f"{name}: expected {self.n_perceptions} perception values"
                f"{f' and {self.n_actions} action values' if width > self.n_perceptions else ''}, got shapes {shapes}"
            )
        scaled = (inputs - self.low[:width].to(inputs.device)) / self.width[:width].to(inputs.device)
        return scaled.to(device=self.memory.inputs.device, dtype=self.memory.inputs.dtype)

    def _predicted(self, inputs: torch.Tensor) -> torch.Tensor:
        """``inputs [B, n_inputs]`` in [0, 1] units -> ``[B, n_perceptions]`` the
        calibrated prediction in those units."""
        current = inputs[:, : self.n_perceptions]
        model = self.model
        if model is None:
            return current.clone()
        with torch.no_grad():
            outputs = model(inputs)
        if not self.predict_change:
            return outputs
        change = changed(current, outputs) - current
        return current + (change if self.calibration is None else self.calibration(change))

    def _targets(self, inputs: torch.Tensor, following: torch.Tensor) -> torch.Tensor:
        """``[n_perceptions]`` the memory's targets of the pair ``inputs [n_inputs]`` ->
        ``following [n_perceptions]`` (both in [0, 1] units)."""
        return change_targets(inputs[: self.n_perceptions], following) if self.predict_change else following

    def _remember(self, inputs: torch.Tensor, following: torch.Tensor) -> None:
        """The pair ``inputs [n_inputs]`` -> ``following [n_perceptions]`` (both in [0, 1]
        units): calibrate on it, store it."""
        current = inputs[: self.n_perceptions]
        if self.calibration is not None and (model := self.model) is not None:
            with torch.no_grad():
                outputs = model(inputs[None])[0]
            self.calibration.update(changed(current, outputs) - current, following - current)
        self.memory.add(inputs, self._targets(inputs, following))
