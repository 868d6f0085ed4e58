"""ChangeCalibration: gains learnt out of sample from a model's past predicted changes."""

import pytest
import torch

from pbga_torch.core.calibration import ChangeCalibration


def scored(calibration: ChangeCalibration, predicted: torch.Tensor, came: torch.Tensor) -> ChangeCalibration:
    for p, c in zip(predicted, came):
        calibration.update(p, c)
    return calibration


def test_the_gain_is_the_least_squares_gain_of_the_past_predictions_clipped_to_0_1():
    generator = torch.Generator().manual_seed(0)
    came = torch.randn(2000, 3, generator=generator)
    noise = torch.randn(2000, 3, generator=generator)
    # output 0 predicts exactly, output 1 twice the change, output 2 noise unrelated to it
    predicted = torch.stack([came[:, 0], 2 * came[:, 1], noise[:, 2]], 1)
    gain = scored(ChangeCalibration.start(3, decay=1.0), predicted, came).gain
    torch.testing.assert_close(gain[:2], torch.tensor([1.0, 0.5]))
    assert gain[2] < 0.05
    # predictions of the wrong sign are not turned round: the gain stops at 0
    assert scored(ChangeCalibration.start(1, 1.0), -came[:, :1], came[:, :1]).gain.item() == 0.0
    torch.testing.assert_close(ChangeCalibration.start(3, 1.0).gain, torch.zeros(3))  # no trust before a score


def test_the_decay_forgets_old_pairs_and_the_gain_scales_the_change():
    came = torch.ones(300, 1)
    early, late = 2 * came[:150], came[150:]  # twice the change at first, then exact
    calibration = scored(ChangeCalibration.start(1, decay=0.95), torch.cat([early, late]), came)
    assert calibration.gain.item() > 0.99
    assert scored(ChangeCalibration.start(1, decay=1.0), torch.cat([early, late]), came).gain.item() < 0.7
    torch.testing.assert_close(calibration(torch.tensor([[0.2]])), (calibration.gain * 0.2)[None])
    with pytest.raises(ValueError, match="decay must be in"):
        ChangeCalibration.start(1, decay=0.0)
