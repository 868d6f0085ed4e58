"""The range checks of every setting, in one place.

A settings dataclass declares the rule of each field with :func:`setting` and calls
:func:`check_settings` from ``__post_init__``. The Hydra application composes the same
dataclasses as structured configs, which check the types and the choices (fields typed
by a ``StrEnum``) when the config is composed; these rules check what a schema cannot
express (ranges, lengths), and the types and choices again for library users who build
the dataclasses in Python, where a choice may be given as its string. A broken rule raises
``ValueError("<Class>.<field> must be <what the rule says>, got <value>")``.

    @dataclass(frozen=True)
    class Config:
        population: int = setting(400, Integer(low=2))

        def __post_init__(self) -> None:
            check_settings(self)
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
import math
import numbers
from collections.abc import Mapping
from typing import Any

import torch


def is_int(value: object) -> bool:
    """An integer, numpy's included; bool is not a number here."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def is_real(value: object) -> bool:
    """A finite real number; bool is not a number here."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


class Rule:
    """What a setting must be. :meth:`check` returns the value in its canonical type
    (int, float, tuple, ...) or raises ``ValueError`` naming ``name``."""

    description = "valid"

    def valid(self, value: Any) -> bool:
        raise NotImplementedError

    def convert(self, value: Any) -> Any:
        return value

    def check(self, name: str, value: Any) -> Any:
        if not self.valid(value):
            raise ValueError(f"{name} must be {self.description}, got {value!r}")
        return self.convert(value)


def _bounds(low: float | None, high: float | None, low_open: bool = False, high_open: bool = False) -> str:
    if low is not None and high is not None:
        return f" in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
    if low is not None:
        return f" {'>' if low_open else '>='} {low:g}"
    if high is not None:
        return f" {'<' if high_open else '<='} {high:g}"
    return ""


@dataclasses.dataclass(frozen=True)
class Integer(Rule):
    """An integer in ``[low, high]`` (None: unbounded on that side)."""

    low: int | None = None
    high: int | None = None

    @property
    def description(self) -> str:
        return "an integer" + _bounds(self.low, self.high)

    def valid(self, value: Any) -> bool:
        return is_int(value) and (self.low is None or value >= self.low) and (self.high is None or value <= self.high)

    def convert(self, value: Any) -> int:
        return int(value)


@dataclasses.dataclass(frozen=True)
class Real(Rule):
    """A finite number between ``low`` and ``high``, each bound closed unless said open."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    noun: str = "a number"

    @property
    def description(self) -> str:
        return self.noun + _bounds(self.low, self.high, self.low_open, self.high_open)

    def valid(self, value: Any) -> bool:
        if not is_real(value):
            return False
        above = self.low is None or (value > self.low if self.low_open else value >= self.low)
        below = self.high is None or (value < self.high if self.high_open else value <= self.high)
        return above and below

    def convert(self, value: Any) -> float:
        return float(value)


#: A probability in [0, 1].
PROBABILITY = Real(0.0, 1.0, noun="a probability")
#: A number > 0.
POSITIVE = Real(0.0, low_open=True)


@dataclasses.dataclass(frozen=True)
class OneOf(Rule):
    """One of a few choices: the members of a string enum (``enum.StrEnum``), given as
    members or as their strings and converted to members, or the items of a tuple."""

    choices: type[enum.StrEnum] | tuple[Any, ...]

    @property
    def _values(self) -> tuple[Any, ...]:
        return tuple(self.choices) if isinstance(self.choices, tuple) else tuple(m.value for m in self.choices)

    @property
    def description(self) -> str:
        return f"one of {list(self._values)}"

    def valid(self, value: Any) -> bool:
        if isinstance(self.choices, tuple):
            return any(value == c and type(value) is type(c) for c in self.choices)
        return isinstance(value, str) and value in self._values

    def convert(self, value: Any) -> Any:
        return value if isinstance(self.choices, tuple) else self.choices(value)


@dataclasses.dataclass(frozen=True)
class Flag(Rule):
    """True or false."""

    description = "true or false"

    def valid(self, value: Any) -> bool:
        return isinstance(value, bool)


@dataclasses.dataclass(frozen=True)
class Text(Rule):
    """A non-empty string."""

    description = "a non-empty string"

    def valid(self, value: Any) -> bool:
        return isinstance(value, str) and bool(value)


@dataclasses.dataclass(frozen=True)
class Each(Rule):
    """A sequence (not a string) whose items each follow ``item``; its length is
    ``length`` when given, else at least ``min_length``; with ``increasing``, each item
    is above the one before. Items are named ``name[i]``."""

    item: Rule
    length: int | None = None
    min_length: int = 1
    increasing: bool = False

    @property
    def description(self) -> str:
        size = f"{self.length}" if self.length is not None else f"at least {self.min_length}"
        return f"a list of {size} items, each {self.item.description}"

    def valid(self, value: Any) -> bool:
        if isinstance(value, (str, bytes, Mapping)) or not hasattr(value, "__len__"):
            return False
        return len(value) == self.length if self.length is not None else len(value) >= self.min_length

    def check(self, name: str, value: Any) -> tuple[Any, ...]:
        super().check(name, value)
        items = tuple(self.item.check(f"{name}[{i}]", v) for i, v in enumerate(value))
        if self.increasing and any(a >= b for a, b in itertools.pairwise(items)):
            raise ValueError(f"{name} must be increasing, got {list(items)}")
        return items


@dataclasses.dataclass(frozen=True)
class Interval(Rule):
    """``[low, high]`` with ``low < high``, as a tuple of floats."""

    description = "[low, high] with low < high"

    def valid(self, value: Any) -> bool:
        return Each(Real(), length=2).valid(value) and all(is_real(v) for v in value) and value[0] < value[1]

    def convert(self, value: Any) -> tuple[float, float]:
        return float(value[0]), float(value[1])


@dataclasses.dataclass(frozen=True)
class MappingOf(Rule):
    """A non-empty mapping from names to values that each follow ``value``; the values
    are named ``name.key``."""

    value: Rule

    @property
    def description(self) -> str:
        return f"a mapping of names to values, each {self.value.description}"

    def valid(self, value: Any) -> bool:
        return isinstance(value, Mapping) and bool(value)

    def check(self, name: str, value: Any) -> dict[str, Any]:
        super().check(name, value)
        return {str(k): self.value.check(f"{name}.{k}", v) for k, v in value.items()}


@dataclasses.dataclass(frozen=True)
class Maybe(Rule):
    """None, or what ``rule`` accepts."""

    rule: Rule

    @property
    def description(self) -> str:
        return f"{self.rule.description} or null"

    def check(self, name: str, value: Any) -> Any:
        if value is None:
            return None
        try:
            return self.rule.check(name, value)
        except ValueError:
            raise ValueError(f"{name} must be {self.description}, got {value!r}") from None


#: The widths of one or more layers, each >= 1.
WIDTHS = Each(Integer(low=1))


def setting(default: Any = dataclasses.MISSING, rule: Rule | None = None, *, factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field whose value :func:`check_settings` checks against ``rule``;
    ``factory`` makes a mutable default."""
    return dataclasses.field(default=default, default_factory=factory, metadata={"rule": rule})


class OnBadData(enum.StrEnum):
    """What to do with a reading that is not finite or not in its range."""

    skip = "skip"  #: refuse it, count it and warn
    error = "error"  #: stop with the reading named


def plain_settings(settings: Any) -> dict[str, Any]:
    """``dataclasses.asdict(settings)`` with every choice (a ``StrEnum`` member) as its
    string, for files that ``torch.load(..., weights_only=True)`` reads back."""

    def plain(items: list[tuple[str, Any]]) -> dict[str, Any]:
        return {key: str(value) if isinstance(value, enum.Enum) else value for key, value in items}

    return dataclasses.asdict(settings, dict_factory=plain)


def check_settings(settings: Any) -> None:
    """Check every field of the dataclass ``settings`` that has a rule, and store its value
    in canonical form (frozen dataclasses included).

    Raises:
        ValueError: ``"<Class>.<field> must be ..., got ..."`` for the first broken rule.
    """
    prefix = type(settings).__name__
    for field in dataclasses.fields(settings):
        rule = field.metadata.get("rule")
        if rule is not None:
            value = rule.check(f"{prefix}.{field.name}", getattr(settings, field.name))
            object.__setattr__(settings, field.name, value)


#: Who a saved state belongs to, as its refusals name it.
ENGINE_STATE = "the saved engine state"


def state_entry(
    state: Mapping[str, Any],
    key: str,
    kind: type,
    where: str = "",
    optional: bool = False,
    required: bool = True,
    owner: str = ENGINE_STATE,
) -> Any:
    """``state[key]`` of a saved state, refused when it is missing (unless not
    ``required``: None then) or not a ``kind`` (or None, when ``optional``), naming the key
    as ``where + key`` of ``owner``.

    Raises:
        ValueError: "<owner> has no <key>" or "<owner>'s <key> must be ..., got ...".
    """
    if key not in state:
        if required:
            raise ValueError(f"{owner} has no {where}{key}")
        return None
    value = state[key]
    if (value is None and optional) or isinstance(value, kind):
        return value
    expected = "a dict" if kind is Mapping else f"a {kind.__name__}"
    raise ValueError(
        f"{owner}'s {where}{key} must be {'None or ' if optional else ''}{expected}, got {type(value).__name__}"
    )


def state_count(
    state: Mapping[str, Any], key: str, low: int, where: str = "", high: int | None = None, owner: str = ENGINE_STATE
) -> int:
    """``state[key]`` (:func:`state_entry`), refused unless it is an integer in ``[low, high]``."""
    value = state_entry(state, key, object, where, owner=owner)
    if not is_int(value) or value < low or (high is not None and value > high):
        bounds = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{owner}'s {where}{key} must be an integer {bounds}, got {value!r}")
    return int(value)


def state_tensor(
    state: Mapping[str, Any],
    key: str,
    shape: tuple[int, ...],
    dtype: torch.dtype | None = None,
    floating: bool = False,
    where: str = "",
    optional: bool = False,
    required: bool = True,
    owner: str = ENGINE_STATE,
) -> torch.Tensor | None:
    """``state[key]`` (:func:`state_entry`), refused unless it is a tensor of ``shape``, of
    ``dtype`` or, with ``floating``, of a real floating-point dtype; None where
    :func:`state_entry` gives None."""
    value = state_entry(state, key, torch.Tensor, where, optional, required, owner)
    if value is None:
        return None
    wrong_dtype = (dtype is not None and value.dtype != dtype) or (floating and not value.is_floating_point())
    if tuple(value.shape) != shape or wrong_dtype:
        kind = "floating-point" if floating else str(dtype).removeprefix("torch.")
        raise ValueError(
            f"{owner}'s {where}{key} must be a {kind} tensor of shape {list(shape)}, "
            f"got {str(value.dtype).removeprefix('torch.')} {list(value.shape)}"
        )
    return value
