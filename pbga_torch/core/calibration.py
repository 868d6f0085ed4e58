"""ChangeCalibration: a learner's predicted change shrunk towards no change by how well its
past predictions of new data did.

On a stream where the next perception is mostly the current one plus noise (a real
robot's sensors read 9 times a second), a model fitted to the memory also fits the noise,
and its predicted changes, added to the current readings, do worse than predicting no
change at all (persistence). The calibration scales each output's predicted change ``p``
by a gain learnt from the pairs the model predicted before it learnt them: the
least-squares gain of the changes ``c`` that came, over those predictions,

    gain = clip(sum w p c / sum w p^2, 0, 1),

with past pairs weighted by ``decay ** age``. A model whose changes carry nothing is
brought back to persistence (gain 0); one whose changes are right keeps them (gain 1);
it starts at 0, so a model is trusted only once its predictions have earned it. This is
the shrinkage of forecasts towards the no-change forecast of time-series practice,
fitted out of sample.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch

from pbga_torch.core.world_model import changed


@dataclass
class ChangeCalibration:
    """Per-output gains on a model's predicted changes, learnt online out of sample
    (:meth:`start` builds one that trusts nothing yet).

    Attributes:
        decay: weight of a pair one step older, in (0, 1] (1: every pair alike).
        predicted_by_came: ``[n_outputs]`` the weighted sum of predicted times actual change.
        predicted_squared: ``[n_outputs]`` the weighted sum of squared predicted changes.
    """

    decay: float
    predicted_by_came: torch.Tensor
    predicted_squared: torch.Tensor

    def __post_init__(self) -> None:
        if not 0.0 < self.decay <= 1.0:
            raise ValueError(f"decay must be in (0, 1], got {self.decay}")

    @classmethod
    def start(
        cls, n_outputs: int, decay: float, device: torch.device | str = "cpu", dtype: torch.dtype = torch.float32
    ) -> ChangeCalibration:
        """Gains of 0 on ``n_outputs`` outputs, sums on ``device`` in ``dtype``."""
        zeros = torch.zeros(n_outputs, device=device, dtype=dtype)
        return cls(decay, zeros, zeros.clone())

    def state_dict(self) -> dict[str, Any]:
        """The calibration as plain values and copies of its sums (for ``torch.save``)."""
        return {
            "decay": self.decay,
            "predicted_by_came": self.predicted_by_came.clone(),
            "predicted_squared": self.predicted_squared.clone(),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any], like: torch.Tensor) -> ChangeCalibration:
        """The calibration of :meth:`state_dict` ``state``, its sums copied to the device
        and dtype of ``like``.

        Raises:
            ValueError: when the state's decay is not in (0, 1].
        """
        return cls(
            float(state["decay"]),
            state["predicted_by_came"].clone().to(like),
            state["predicted_squared"].clone().to(like),
        )

    @property
    def gain(self) -> torch.Tensor:
        """``[n_outputs]`` the gains in [0, 1] (0 before any prediction was scored)."""
        # where no change was predicted both sums are 0, and so is the gain
        tiny = torch.finfo(self.predicted_squared.dtype).tiny
        return (self.predicted_by_came / self.predicted_squared.clamp_min(tiny)).clamp(0.0, 1.0)

    def __call__(self, change: torch.Tensor) -> torch.Tensor:
        """``change [..., n_outputs]`` predicted -> the calibrated change, same shape."""
        return self.gain * change

    def update(self, predicted: torch.Tensor, came: torch.Tensor) -> None:
        """Score one prediction: ``predicted [n_outputs]``, the change the model predicted
        before it learnt the pair (uncalibrated), and ``came [n_outputs]``, the change that
        came."""
        self.predicted_by_came.mul_(self.decay).add_(predicted * came)
        self.predicted_squared.mul_(self.decay).add_(predicted * predicted)


def prequential_prediction(
    current: torch.Tensor, outputs: torch.Tensor, following: torch.Tensor, calibration: ChangeCalibration | None
) -> torch.Tensor:
    """A change model's prediction of one new pair, in readings, scored on the way.

    Args:
        current: ``[1, n]`` the readings the pair starts from.
        outputs: ``[1, n]`` the model's outputs for it, change targets
            (:func:`~pbga_torch.core.world_model.change_targets`).
        following: ``[1, n]`` the readings that came, which only the calibration sees,
            after it has scaled this prediction by the gains of the earlier pairs.
        calibration: scales the change and scores it; None keeps the change as it is.

    Returns:
        ``[1, n]`` the predicted readings.
    """
    change = changed(current, outputs) - current
    if calibration is not None:
        raw, change = change, calibration(change)
        calibration.update(raw[0], following[0] - current[0])
    return current + change
