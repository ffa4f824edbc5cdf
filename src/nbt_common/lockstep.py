"""Per-tick pairing of a node's inputs for the lockstep protocol (ROS-free).

Every producer publishes each per-tick output exactly once per control tick, and topics are
reliable and FIFO, so the n-th message on every input topic belongs to the same tick. A
:class:`TickSync` keeps one FIFO per input; :meth:`TickSync.pop` returns a complete tick only
when every FIFO holds its element. Feedback inputs (produced later in the tick, e.g. A_B and P_B
into the supervisor) are pre-seeded with one default element, so tick k pairs them with tick
k-1's value.

Inputs whose ``header.stamp`` identifies the tick carry a stamp: when the heads' stamps differ
(a message was lost or a producer restarted), the older heads are dropped, counted in
:attr:`TickSync.resyncs`, and pairing continues from the newest stamp. A FIFO that exceeds its
depth drops its oldest element, counted in :attr:`TickSync.overflows`.

Stale inputs: :meth:`TickSync.pop_stale` gives up waiting for stamped inputs that have fallen a
given number of ticks behind the others (a sensor stream that stopped) and returns the tick
without them. Unstamped inputs are never given up: pairing them by order cannot skip a tick.

See docs/interfaces.md, "Lockstep tick protocol".
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["Tick", "TickSync", "UnknownInput"]


class UnknownInput(KeyError):
    """A value was pushed for an input the TickSync was not built with."""


@dataclass(frozen=True)
class Tick:
    """One control tick's inputs."""

    stamp_ns: int | None
    """t_k from the stamped inputs (None when the node has none)."""
    values: Mapping[str, Any]
    stale: frozenset[str] = frozenset()
    """Stamped inputs missing from this tick (:meth:`TickSync.pop_stale`); absent from ``values``."""


@dataclass
class _Item:
    value: Any
    stamp_ns: int | None


class TickSync:
    """FIFO per input; a tick is ready when every FIFO is non-empty and the stamps agree."""

    def __init__(
        self,
        inputs: Iterable[str],
        *,
        stamped: Iterable[str] = (),
        seeds: Mapping[str, Any] | None = None,
        depth: int = 1000,
    ) -> None:
        self._names = tuple(inputs)
        self._stamped = frozenset(stamped)
        self._seeds = dict(seeds or {})
        unknown = (self._stamped | set(self._seeds)) - set(self._names)
        if unknown:
            raise UnknownInput(f"not inputs: {sorted(unknown)}")
        if self._stamped & set(self._seeds):
            raise ValueError("a seeded feedback input cannot identify the tick by its stamp")
        self._depth = depth
        self.resyncs = 0
        self.overflows = 0
        self._queues: dict[str, deque[_Item]] = {}
        self.reset()

    @property
    def inputs(self) -> tuple[str, ...]:
        return self._names

    def reset(self) -> None:
        """Empty every FIFO and pre-seed the feedback inputs again."""
        self._queues = {n: deque() for n in self._names}
        for name, value in self._seeds.items():
            self._queues[name].append(_Item(value, None))

    def push(self, name: str, value: Any, stamp_ns: int | None = None) -> None:
        """Append one received value; ``stamp_ns`` is required for stamped inputs."""
        queue = self._queues.get(name)
        if queue is None:
            raise UnknownInput(name)
        if name in self._stamped and stamp_ns is None:
            raise ValueError(f"input {name!r} is stamped: pass stamp_ns")
        if len(queue) >= self._depth:
            queue.popleft()
            self.overflows += 1
        queue.append(_Item(value, stamp_ns if name in self._stamped else None))

    def pending(self, name: str) -> int:
        """Number of values waiting on one input."""
        return len(self._queues[name])

    def ready(self) -> bool:
        """True when :meth:`pop` would return a tick."""
        self._align()
        return all(self._queues[n] for n in self._names)

    def pop(self) -> Tick | None:
        """The oldest complete tick, removed from the FIFOs; None when not ready."""
        if not self.ready():
            return None
        items = {n: self._queues[n].popleft() for n in self._names}
        stamps = {items[n].stamp_ns for n in self._stamped}
        stamp = stamps.pop() if stamps else None
        return Tick(stamp, {n: item.value for n, item in items.items()})

    def pop_stale(self, lag_ticks: int) -> Tick | None:
        """The oldest tick without its missing inputs, when only stamped inputs are missing and
        another stamped input holds at least ``lag_ticks`` ticks; None otherwise (wait, or :meth:`pop`)."""
        self._align()
        missing = frozenset(n for n in self._names if not self._queues[n])
        waiting = [len(self._queues[n]) for n in self._stamped if n not in missing]
        if not missing or missing - self._stamped or not waiting or max(waiting) < lag_ticks:
            return None
        items = {n: self._queues[n].popleft() for n in self._names if n not in missing}
        stamps = {items[n].stamp_ns for n in self._stamped if n in items}
        return Tick(stamps.pop() if stamps else None, {n: item.value for n, item in items.items()}, missing)

    def _align(self) -> None:
        """Drop stamped heads older than the newest stamped head (lost or late messages)."""
        while True:
            heads = [self._queues[n][0].stamp_ns for n in self._stamped if self._queues[n]]
            if len(heads) < 2 or min(heads) == max(heads):
                return
            newest = max(heads)
            for n in self._stamped:
                q = self._queues[n]
                if q and q[0].stamp_ns < newest:  # type: ignore[operator]
                    q.popleft()
                    self.resyncs += 1
