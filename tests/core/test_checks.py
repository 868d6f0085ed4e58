"""The rules every setting is checked by: what they accept, convert and refuse."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
import pytest
import torch

from pbga_torch.core.checks import (
    PROBABILITY,
    WIDTHS,
    Each,
    Flag,
    Integer,
    Interval,
    MappingOf,
    Maybe,
    OneOf,
    Real,
    check_settings,
    plain_settings,
    setting,
)
from pbga_torch.core.config import PBGAConfig
from pbga_torch.core.memory import MemoryPolicy


@pytest.mark.parametrize(
    ("rule", "value", "expected"),
    [
        (Integer(low=2), 3, 3),
        (Integer(low=2), np.int64(3), 3),
        (Integer(1, 10), 10, 10),
        (Real(0.0, low_open=True), 2, 2.0),
        (PROBABILITY, 1, 1.0),
        (OneOf(("fifo", "diverse")), "fifo", "fifo"),
        (OneOf(MemoryPolicy), "diverse", MemoryPolicy.diverse),
        (OneOf(MemoryPolicy), MemoryPolicy.fifo, MemoryPolicy.fifo),
        (Flag(), False, False),
        (WIDTHS, [8, 4], (8, 4)),
        (Interval(), [0, 5], (0.0, 5.0)),
        (MappingOf(Each(Integer(low=0))), {"front": [0, 1]}, {"front": (0, 1)}),
        (Maybe(Integer(low=2)), None, None),
        (Each(Integer(), min_length=0, increasing=True), [2, 4], (2, 4)),
    ],
)
def test_a_rule_accepts_and_converts(rule, value, expected):
    checked = rule.check("x", value)
    assert checked == expected and type(checked) is type(expected)


@pytest.mark.parametrize(
    ("rule", "value", "message"),
    [
        (Integer(low=2), 1, "x must be an integer >= 2, got 1"),
        (Integer(low=2), True, "x must be an integer >= 2, got True"),
        (Integer(low=2), 2.0, "x must be an integer >= 2, got 2.0"),
        (Integer(1, 10), 11, "x must be an integer in [1, 10], got 11"),
        (Real(0.0, low_open=True), 0.0, "x must be a number > 0, got 0.0"),
        (Real(0.0, 1.0), float("nan"), "x must be a number in [0, 1], got nan"),
        (Real(), float("inf"), "x must be a number, got inf"),
        (PROBABILITY, "0.5", "x must be a probability in [0, 1], got '0.5'"),
        (OneOf(("fifo", "diverse")), "lifo", "x must be one of ['fifo', 'diverse'], got 'lifo'"),
        (OneOf((True, False)), 1, "x must be one of [True, False], got 1"),
        (OneOf(MemoryPolicy), "lifo", "x must be one of ['fifo', 'diverse'], got 'lifo'"),
        (OneOf(MemoryPolicy), 0, "x must be one of ['fifo', 'diverse'], got 0"),
        (Flag(), "yes", "x must be true or false, got 'yes'"),
        (WIDTHS, [], "x must be a list of at least 1 items, each an integer >= 1, got []"),
        (WIDTHS, "88", "x must be a list of at least 1 items, each an integer >= 1, got '88'"),
        (WIDTHS, (8, 0), "x[1] must be an integer >= 1, got 0"),
        (Each(Real(), length=2), [1.0], "x must be a list of 2 items, each a number, got [1.0]"),
        (Each(Integer(), increasing=True), [4, 4], "x must be increasing, got [4, 4]"),
        (Interval(), [5, 0], "x must be [low, high] with low < high, got [5, 0]"),
        (MappingOf(Each(Integer(low=0))), {"front": [-1]}, "x.front[0] must be an integer >= 0, got -1"),
        (MappingOf(Integer()), {}, "x must be a mapping of names to values, each an integer, got {}"),
        (Maybe(Integer(low=2)), 1, "x must be an integer >= 2 or null, got 1"),
    ],
)
def test_a_rule_refuses_naming_the_setting_and_the_range(rule, value, message):
    with pytest.raises(ValueError) as error:
        rule.check("x", value)
    assert str(error.value) == message


@dataclass(frozen=True)
class Settings:
    size: int = setting(4, Integer(low=1))
    widths: tuple[int, ...] = setting((2,), WIDTHS)
    name: str = "free"

    def __post_init__(self) -> None:
        check_settings(self)


def test_check_settings_checks_every_field_with_a_rule_and_stores_the_canonical_value():
    settings = Settings(size=np.int32(3), widths=[5, 6])
    assert settings.size == 3 and type(settings.size) is int and settings.widths == (5, 6)
    with pytest.raises(ValueError, match=r"^Settings\.size must be an integer >= 1, got 0$"):
        Settings(size=0)
    assert Settings(name=3).name == 3  # a field without a rule is left as it is


def test_plain_settings_give_choices_as_strings_for_weights_only_files():
    plain = plain_settings(PBGAConfig(dtype="float64"))
    assert plain["dtype"] == "float64" and type(plain["dtype"]) is str
    buffer = io.BytesIO()
    torch.save(plain, buffer)
    buffer.seek(0)
    assert torch.load(buffer, weights_only=True) == plain
