"""ShortTermMemory: a ring buffer of action-perception pairs on the device.

Each pair is ``(inputs, targets)``: for a world model, the perception and action at
time t, and the perception at t + 1. The memory is the fitness of the models, so it is
dynamic: each engine step evaluates on the memory as it is then.
"""

from __future__ import annotations

import enum
from typing import Any

import torch

from pbga_torch.core.checks import Integer, OneOf


class MemoryPolicy(enum.StrEnum):
    """What a new pair replaces in a full memory (see :class:`ShortTermMemory`)."""

    fifo = "fifo"
    diverse = "diverse"


#: Inputs closer than this in every entry are the same situation for ``"diverse"``.
MATCH_TOLERANCE = 1e-6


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
        device, dtype: where and how the pairs are stored.
    """

    def __init__(
        self,
        capacity: int,
        n_inputs: int,
        n_outputs: int,
        policy: MemoryPolicy | str = MemoryPolicy.fifo,
        device: str | torch.device = "cpu",
        dtype: torch.dtype = torch.float32,
    ) -> None:
        capacity, n_inputs, n_outputs = (
            Integer(low=1).check(f"ShortTermMemory.{name}", value)
            for name, value in (("capacity", capacity), ("n_inputs", n_inputs), ("n_outputs", n_outputs))
        )
        policy = OneOf(MemoryPolicy).check("ShortTermMemory.policy", policy)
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
    def added_at(self) -> torch.Tensor:
        """``[len]`` long: when each stored pair was written, in the order of :attr:`inputs`;
        a pair written later has a larger number (the newest, the largest)."""
        return self._stamps[: self._size].clone()

    def add(self, inputs: torch.Tensor, targets: torch.Tensor) -> None:
        """Store one pair (``[n_inputs]``, ``[n_outputs]``) or a batch
        (``[B, n_inputs]``, ``[B, n_outputs]``).

        Raises:
            ValueError: on a wrong shape or a NaN/inf value; nothing is stored then.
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

    def _checked(self, name: str, value: torch.Tensor, width: int) -> torch.Tensor:
        value = torch.as_tensor(value)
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

    def state_dict(self) -> dict[str, Any]:
        return {
            "capacity": self.capacity,
            "n_inputs": self.n_inputs,
            "n_outputs": self.n_outputs,
            "policy": str(self.policy),
            "inputs": self._inputs.clone(),
            "targets": self._targets.clone(),
            "size": self._size,
            "next": self._next,
            "stamps": self._stamps.clone(),
            "added": self._added,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key in ("capacity", "n_inputs", "n_outputs", "policy"):
            if state[key] != getattr(self, key):
                raise ValueError(f"saved memory has {key}={state[key]!r}, this one {getattr(self, key)!r}")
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

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], device: str | torch.device = "cpu") -> ShortTermMemory:
        memory = cls(
            state["capacity"],
            state["n_inputs"],
            state["n_outputs"],
            state["policy"],
            device=device,
            dtype=state["inputs"].dtype,
        )
        memory.load_state_dict(state)
        return memory
