"""The prequential protocol of the replay task: where the stream stands
(:class:`ReplayState`), and one pair streamed through every learner
(:func:`prequential_step`): predicted first, then stored, then learnt from. PBGA is an
:class:`~pbga_torch.core.online.OnlineWorldModel`, which keeps its own memory and
calibration; the baselines share the replay's memory and their calibrations are here."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from typing import Any

import torch

from pbga_torch import baselines
from pbga_torch.core.calibration import ChangeCalibration, prequential_prediction
from pbga_torch.core.memory import ShortTermMemory
from pbga_torch.core.online import OnlineWorldModel
from pbga_torch.core.world_model import change_targets
from pbga_torch.tracking.tensorboard import TensorBoardLogger

#: The replay's learners by name: the baselines, and PBGA as an online world model.
Learners = dict[str, baselines.Learner | OnlineWorldModel]


def predicts_raw_change(learner: baselines.Learner | OnlineWorldModel, predict_change: bool) -> bool:
    """Whether ``learner``'s predictions are changes that the replay turns back into
    readings and calibrates (:func:`~pbga_torch.baselines.predicts_change`); an online
    world model predicts the readings, calibrated by itself."""
    return not isinstance(learner, OnlineWorldModel) and baselines.predicts_change(learner, predict_change)


@dataclass
class ReplayState:
    """Where the stream stands, saved in every checkpoint with the learners and the memory.

    Attributes:
        pairs: the pairs streamed so far, which is the index of the next one.
        predictions: ``{learner: [N - 1, n_outputs]}``, row t - 1 the prediction of pair t
            (pair 0 has no model before it); NaN where no pair has been predicted yet.
        running: ``{learner: sum of the per-pair MSE so far}`` (the TensorBoard curves).
        seconds: ``{learner: seconds spent learning so far}``.
        calibrations: ``{learner: its ChangeCalibration}`` for the learners whose predicted
            changes are calibrated (:attr:`~pbga_torch.tasks.replay.ReplayConfig.calibrate_change`).
    """

    pairs: int
    predictions: dict[str, torch.Tensor]
    running: dict[str, float]
    seconds: dict[str, float]
    calibrations: dict[str, ChangeCalibration]

    @classmethod
    def start(
        cls,
        names: tuple[str, ...],
        n_pairs: int,
        n_outputs: int,
        device: torch.device,
        calibrated: tuple[str, ...] = (),
        decay: float = 1.0,
    ) -> ReplayState:
        """The state before the first of ``n_pairs`` pairs, with a calibration for each
        learner of ``calibrated``."""
        return cls(
            pairs=0,
            predictions={name: torch.full((n_pairs - 1, n_outputs), float("nan"), device=device) for name in names},
            running=dict.fromkeys(names, 0.0),
            seconds=dict.fromkeys(names, 0.0),
            calibrations={name: ChangeCalibration.start(n_outputs, decay, device) for name in calibrated},
        )


def replay_state_to_plain(state: ReplayState) -> dict[str, Any]:
    """``state`` as plain data for a checkpoint (the calibrations as dicts of their fields)."""
    return {
        "pairs": state.pairs,
        "predictions": dict(state.predictions),
        "running": dict(state.running),
        "seconds": dict(state.seconds),
        "calibrations": {name: dataclasses.asdict(c) for name, c in state.calibrations.items()},
    }


def replay_state_from_plain(plain: dict[str, Any]) -> ReplayState:
    """The :class:`ReplayState` of :func:`replay_state_to_plain`."""
    return ReplayState(
        pairs=int(plain["pairs"]),
        predictions=dict(plain["predictions"]),
        running=dict(plain["running"]),
        seconds=dict(plain["seconds"]),
        calibrations={name: ChangeCalibration(**fields) for name, fields in plain["calibrations"].items()},
    )


def prequential_step(
    learners: Learners,
    memory: ShortTermMemory,
    inputs: torch.Tensor,
    targets: torch.Tensor,
    state: ReplayState,
    logger: TensorBoardLogger,
    predict_change: bool = False,
) -> None:
    """Stream pair ``t = state.pairs``: predict it with every current model (from pair 1
    on), store it in ``memory``, let every learner learn (an online world model from the
    pair itself, into its own memory), and count it in ``state``; logged at step t.

    Args:
        inputs: ``[N, n_inputs]``, the sensors first; targets: ``[N, n_outputs]``.
        predict_change: ``memory`` holds change targets, and the learners but persistence
            predict the change (:attr:`~pbga_torch.tasks.replay.ReplayConfig.predict_change`); those with a
            calibration in ``state`` have their change scaled by it (by the pairs before
            this one), which then scores the uncalibrated change against the one that came.
    """
    t = state.pairs
    pair_inputs, pair_targets = inputs[t : t + 1], targets[t : t + 1]
    current = pair_inputs[:, : pair_targets.shape[1]]
    if t > 0:
        for name, learner in learners.items():
            online = isinstance(learner, OnlineWorldModel)
            predicted = learner.predict_scaled(pair_inputs) if online else learner.predict(pair_inputs)
            if predicts_raw_change(learner, predict_change):
                predicted = prequential_prediction(current, predicted, pair_targets, state.calibrations.get(name))
            state.predictions[name][t - 1] = predicted[0]
            state.running[name] += float((state.predictions[name][t - 1] - pair_targets[0]).square().mean())
            logger.scalar(f"replay/prequential_mse/{name}", state.running[name] / t, t)
    memory.add(pair_inputs, change_targets(current, pair_targets) if predict_change else pair_targets)
    for name, learner in learners.items():
        began = time.perf_counter()
        if isinstance(learner, OnlineWorldModel):
            learner.observe_pair(current[0], pair_inputs[0, current.shape[1] :], pair_targets[0])
        else:
            learner.learn(memory)
        state.seconds[name] += time.perf_counter() - began
    model = learners["pbga"].model
    logger.scalar("replay/pbga_expressed_hidden_units", sum(sum(m.expressed[:-1]) for m in model.networks), t)
    logger.scalar("replay/pbga_modules", len(model.networks), t)
    state.pairs += 1
