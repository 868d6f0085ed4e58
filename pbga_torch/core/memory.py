"""ShortTermMemory: a ring buffer of action-perception pairs on the device.

Each pair is ``(inputs, targets)``: for a world model, the perception and action at
time t, and the perception at t + 1. The memory is the fitness of the models, so it is
dynamic: each engine step evaluates on the memory as it is then.
"""

from __future__ import annotations

import enum
from collections.abc import Mapping
from typing import Any

import torch

from pbga_torch.core.checks import Flag, Integer, OneOf, state_count, state_entry, state_tensor


class MemoryPolicy(enum.StrEnum):
    """What a new pair replaces in a full memory (see :class:`ShortTermMemory`)."""

    fifo = "fifo"
    diverse = "diverse"


#: Inputs closer than this in every entry are the same situation for ``"diverse"``.
MATCH_TOLERANCE = 1e-6

#: What the refusals of :meth:`ShortTermMemory.load_state_dict` call the state.
MEMORY_STATE = "the saved memory"


class ShortTermMemory:
    """A bounded store of action-perception pairs.

    Args:
        capacity: pairs kept (>= 1).
        n_inputs: width of an input vector.
        n_outputs: width of a target vector.
        policy: ``"fifo"``: a new pair replaces the oldest once the memory is full.
            ``"diverse"``: a new pair replaces a stored pair whose inputs match its own
            (every input within :data:`MATCH_TOLERANCE`: the same situation, whose newest
            outcome is the one that holds); else it is appended while there is room; else
            it replaces the stored pair nearest to it in input space, distances measured
            in units of each input's standard deviation over the stored pairs (an input
            that does not vary counts in its own units). Rare situations stay, and a
            changed world does not leave contradictory pairs behind.
        device, dtype: where and how the pairs are stored (a real floating-point dtype).
        scaled: the engine scales the pairs by the memory's statistics
            (``PBGAConfig.scaling="memory"``), so targets may be any finite values. False
            (the default): every target must lie in [0, 1], the range of the networks'
            sigmoid outputs (0 and 1 are its limits, which a model approaches).
    """

    def __init__(
        self,
        capacity: int,
        n_inputs: int,
        n_outputs: int,
        policy: MemoryPolicy | str = MemoryPolicy.fifo,
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float32,
        scaled: bool = False,
    ) -> None:
        capacity, n_inputs, n_outputs = (
            Integer(low=1).check(f"ShortTermMemory.{name}", value)
            for name, value in (("capacity", capacity), ("n_inputs", n_inputs), ("n_outputs", n_outputs))
        )
        policy = OneOf(MemoryPolicy).check("ShortTermMemory.policy", policy)
        if not isinstance(dtype, torch.dtype) or not dtype.is_floating_point:
            raise ValueError(f"ShortTermMemory.dtype must be a real floating-point torch dtype, got {dtype!r}")
        self.scaled = Flag().check("ShortTermMemory.scaled", scaled)
        self.capacity = capacity
        self.n_inputs = n_inputs
        self.n_outputs = n_outputs
        self.policy = policy
        self._inputs = torch.zeros(capacity, n_inputs, device=device, dtype=dtype)
        self._targets = torch.zeros(capacity, n_outputs, device=device, dtype=dtype)
        self._size = 0
        self._next = 0  # the slot FIFO writes next
        self._stamps = torch.zeros(capacity, dtype=torch.long, device=device)  # when each slot was written
        self._added = 0  # pairs added so far
        self._revision = 0  # changes to the stored pairs so far

    def __len__(self) -> int:
        return self._size

    @property
    def inputs(self) -> torch.Tensor:
        """Stored inputs, ``[len, n_inputs]`` (a view)."""
        return self._inputs[: self._size]

    @property
    def targets(self) -> torch.Tensor:
        """Stored targets, ``[len, n_outputs]`` (a view)."""
        return self._targets[: self._size]

    @property
    def revision(self) -> int:
        """How many times the stored pairs have changed (by :meth:`add`,
        :meth:`keep_newest` or :meth:`load_state_dict`) since the memory was made: a memory
        whose revision has not moved holds the same pairs."""
        return self._revision

    @property
    def added_at(self) -> torch.Tensor:
        """``[len]`` long: when each stored pair was written, in the order of :attr:`inputs`;
        a pair written later has a larger number (the newest, the largest)."""
        return self._stamps[: self._size].clone()

    def held_out(self, share: float) -> torch.Tensor:
        """``[len]`` bool: the stored pairs held back for validation when a ``share`` in
        [0, 1) of them is: the pair added as number t (:attr:`added_at`) is held back when
        ``floor((t + 1) share) > floor(t share)``, which holds back one pair of every
        ``1 / share`` added, spread evenly over time, each on its side for as long as it
        is stored."""
        stamps = self._stamps[: self._size].to(torch.float64)
        return torch.floor((stamps + 1) * share) > torch.floor(stamps * share)

    def add(self, inputs: torch.Tensor, targets: torch.Tensor) -> None:
        """Store one pair (``[n_inputs]``, ``[n_outputs]``) or a batch
        (``[B, n_inputs]``, ``[B, n_outputs]``).

        Raises:
            ValueError: on a wrong shape, bool or complex values, a NaN/inf value, or (in
                a memory that is not ``scaled``) a target outside [0, 1]; nothing is
                stored then.
        """
        inputs = self._checked("inputs", inputs, self.n_inputs)
        targets = self._checked("targets", targets, self.n_outputs)
        if inputs.shape[0] != targets.shape[0]:
            raise ValueError(
                f"inputs and targets must hold the same number of pairs, got "
                f"{inputs.shape[0]} inputs and {targets.shape[0]} targets"
            )
        if self.policy == "fifo":
            self._add_fifo(inputs, targets)
        else:
            # Each new pair may replace one added just before it, so they go one by one.
            for row in range(inputs.shape[0]):
                self._add_diverse(inputs[row], targets[row])
        self._revision += 1

    def _checked(self, name: str, value: torch.Tensor, width: int) -> torch.Tensor:
        value = torch.as_tensor(value)
        if value.dtype == torch.bool or value.is_complex():
            raise ValueError(f"{name} must be real numbers, got {str(value.dtype).removeprefix('torch.')} values")
        shape = list(value.shape)
        if value.dim() == 1:
            value = value[None]
        if value.dim() != 2 or value.shape[1] != width:
            raise ValueError(f"{name} must have shape [{width}] or [B, {width}], got {shape}")
        # Checked after the cast: a finite float64 such as 1e39 is inf in a float32 memory.
        value = value.to(device=self._inputs.device, dtype=self._inputs.dtype)
        bad = ~torch.isfinite(value)
        if bad.any():
            where = bad.nonzero().tolist()[:5]
            raise ValueError(
                f"{name} holds values that are not finite as {self._inputs.dtype} (NaN, inf, or beyond its range) "
                f"at [row, column] {where}{' ...' if bad.sum() > 5 else ''}"
            )
        if name == "targets" and not self.scaled:
            _check_unit_targets(value, "targets")
        return value

    def _add_fifo(self, inputs: torch.Tensor, targets: torch.Tensor) -> None:
        # Of a batch larger than the memory only the newest pairs stay; the others count as
        # added (and replaced at once), so that the stamps go on from the whole batch.
        dropped = max(0, inputs.shape[0] - self.capacity)
        inputs, targets = inputs[dropped:], targets[dropped:]
        slots = (self._next + torch.arange(inputs.shape[0], device=inputs.device)) % self.capacity
        self._inputs[slots] = inputs
        self._targets[slots] = targets
        self._stamps[slots] = self._added + dropped + torch.arange(inputs.shape[0], device=slots.device)
        self._added += dropped + inputs.shape[0]
        self._next = (self._next + inputs.shape[0]) % self.capacity
        self._size = min(self.capacity, self._size + inputs.shape[0])

    def _add_diverse(self, inputs: torch.Tensor, targets: torch.Tensor) -> None:
        stored = self.inputs
        matches = ((stored - inputs).abs() <= MATCH_TOLERANCE).all(1).nonzero()
        if len(matches):
            slot = int(matches[0])
        elif self._size < self.capacity:
            slot = self._size
            self._size += 1
        else:
            scale = stored.std(0, unbiased=False)
            scale = torch.where(scale > 0, scale, 1.0)
            slot = int(((stored - inputs) / scale).square().sum(1).argmin())
        self._inputs[slot] = inputs
        self._targets[slot] = targets
        self._stamps[slot] = self._added
        self._added += 1

    def keep_newest(self, n: int) -> None:
        """Forget every pair but the ``n`` added last (all of them if there are fewer);
        the kept pairs stay in the order they were added, and a FIFO memory goes on
        replacing the oldest of them first."""
        n = min(Integer(low=0).check("ShortTermMemory.keep_newest n", n), self._size)
        kept = self._stamps[: self._size].argsort(descending=True)[:n].flip(0)
        self._inputs[:n] = self._inputs[kept]  # indexing by a tensor copies, so the rows may overlap
        self._targets[:n] = self._targets[kept]
        self._stamps[:n] = self._stamps[kept]
        self._size = n
        self._next = n % self.capacity
        self._revision += 1

    def state_dict(self) -> dict[str, Any]:
        return {
            "capacity": self.capacity,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "policy": str(self.policy),
            "scaled": self.scaled,
            "inputs": self._inputs.clone(),
            "targets": self._targets.clone(),
            "size": self._size,
            "next": self._next,
            "stamps": self._stamps.clone(),
            "added": self._added,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore a state from :meth:`state_dict`, checked whole
        (:meth:`check_state`) before anything is copied, so that a refused state leaves
        the memory as it was.

        Raises:
            ValueError: naming the key that is missing or wrong, or the first of
                ``capacity``, ``n_inputs``, ``n_outputs``, ``policy`` and ``scaled`` that
                differs from this memory's.
        """
        self.check_state(state)
        self.check_fits(state)
        self._inputs.copy_(state["inputs"])
        self._targets.copy_(state["targets"])
        self._size = int(state["size"])
        self._next = int(state["next"])
        if "stamps" in state:
            self._stamps.copy_(state["stamps"])
            self._added = int(state["added"])
        else:  # saved before the memory kept them: the FIFO order, oldest at the next slot
            full = self._size == self.capacity
            order = (self._next + torch.arange(self._size)) % self.capacity if full else torch.arange(self._size)
            self._stamps[order.to(self._stamps.device)] = torch.arange(self._size, device=self._stamps.device)
            self._added = self._size
        self._revision += 1

    def check_fits(self, state: dict[str, Any]) -> None:
        """Refuse a saved memory (checked by :meth:`check_state`) of another capacity,
        width, policy or scaling than this one's."""
        for key in ("capacity", "n_inputs", "n_outputs", "policy", "scaled"):
            if state[key] != getattr(self, key):
                raise ValueError(f"saved memory has {key}={state[key]!r}, this one {getattr(self, key)!r}")

    @staticmethod
    def check_state(state: Any, owner: str = MEMORY_STATE, where: str = "") -> None:
        """Refuse a saved memory (:meth:`state_dict`) with a missing key or a value of
        the wrong kind, shape or range: sizes, a policy, real floating-point pairs of the
        saved widths, finite stored pairs (in [0, 1] when not ``scaled``), and a size and
        next slot within the capacity. Refusals name the key as ``where + key`` of ``owner``.

        Raises:
            ValueError: "<owner> has no <key>" or "<owner>'s <key> must be ..., got ...".
        """
        if not isinstance(state, Mapping):
            raise ValueError(f"{owner} must be a dict, got {type(state).__name__}")
        sizes = [state_count(state, key, 1, where, owner=owner) for key in ("capacity", "n_inputs", "n_outputs")]
        capacity, n_inputs, n_outputs = sizes
        policy = state_entry(state, "policy", str, where, owner=owner)
        if policy not in tuple(MemoryPolicy):
            raise ValueError(f"{owner}'s {where}policy must be one of {[str(p) for p in MemoryPolicy]}, got {policy!r}")
        scaled = state_entry(state, "scaled", bool, where, owner=owner)
        inputs = state_tensor(state, "inputs", (capacity, n_inputs), floating=True, where=where, owner=owner)
        targets = state_tensor(state, "targets", (capacity, n_outputs), floating=True, where=where, owner=owner)
        size = state_count(state, "size", 0, where, high=capacity, owner=owner)
        state_count(state, "next", 0, where, high=capacity - 1, owner=owner)
        if "stamps" in state:
            state_tensor(state, "stamps", (capacity,), dtype=torch.long, where=where, owner=owner)
            state_count(state, "added", 0, where, owner=owner)
        for key, stored in (("inputs", inputs[:size]), ("targets", targets[:size])):
            if not torch.isfinite(stored).all():
                raise ValueError(f"{owner}'s {where}{key} hold values that are not finite among the {size} stored")
        if not scaled:
            _check_unit_targets(targets[:size], f"{owner}'s {where}targets")

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], device: str | torch.device = "cpu") -> ShortTermMemory:
        """A new memory on ``device`` holding a saved one (:meth:`load_state_dict`)."""
        cls.check_state(state)
        memory = cls(
            state["capacity"],
            state["n_inputs"],
            state["n_outputs"],
            state["policy"],
            device=device,
            dtype=state["inputs"].dtype,
            scaled=state["scaled"],
        )
        memory.load_state_dict(state)
        return memory


def _check_unit_targets(targets: torch.Tensor, name: str) -> None:
    """Refuse ``targets [B, n_outputs]`` outside [0, 1], naming ``name`` and the first positions."""
    outside = (targets < 0) | (targets > 1)
    if outside.any():
        where = outside.nonzero().tolist()[:5]
        raise ValueError(
            f"{name} must lie in [0, 1], the range of the networks' sigmoid outputs, unless the memory is "
            f'scaled (ShortTermMemory(..., scaled=True) for PBGAConfig(scaling="memory")); '
            f"got values outside at [row, column] {where}{' ...' if outside.sum() > 5 else ''}"
        )
