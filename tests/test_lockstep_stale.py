"""Stale stamped inputs (TickSync.pop_stale): given up after a lag, never the order-paired ones."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from nbt_common.lockstep import TickSync

T_S_NS = 10_000_000
INPUTS = ("theta", "load", "a_b")
STAMPED = ("theta", "load")


class DriverClock:
    """The node's clock: t_k of the newest tick the driver published [ns]."""

    def __init__(self) -> None:
        self.ns = 0

    def publish(self, k: int) -> int:
        self.ns = max(self.ns, k * T_S_NS)
        return k * T_S_NS


def supervisor_like(clock: DriverClock | None = None) -> TickSync:
    clock = clock or DriverClock()
    return TickSync(INPUTS, stamped=STAMPED, seeds={"a_b": "seed"}, tick_ns=T_S_NS, clock_ns=lambda: clock.ns)


def test_a_stopped_stamped_input_is_given_up_after_the_lag() -> None:
    clock = DriverClock()
    sync = supervisor_like(clock)
    for k in range(3):  # the load stops after tick 0
        sync.push("theta", f"theta{k}", clock.publish(k))
        if k == 0:
            sync.push("load", "load0", 0)
    assert sync.pop().values == {"theta": "theta0", "load": "load0", "a_b": "seed"}
    sync.push("a_b", "a_b0")
    assert sync.pop() is None
    assert sync.pop_stale(3) is None  # only 2 ticks waiting
    sync.push("theta", "theta3", clock.publish(3))
    tick = sync.pop_stale(3)
    assert tick is not None and tick.stamp_ns == T_S_NS and tick.stale == frozenset({"load"})
    assert tick.values == {"theta": "theta1", "a_b": "a_b0"}


def test_an_order_paired_input_is_never_given_up() -> None:
    sync = supervisor_like()
    sync.pop_stale(1)  # nothing yet
    for k in range(5):
        sync.push("theta", f"theta{k}", k * T_S_NS)
        sync.push("load", f"load{k}", k * T_S_NS)
    assert sync.pop().values["a_b"] == "seed"  # then no A_B arrives
    assert sync.pop() is None and sync.pop_stale(1) is None and sync.pending("theta") == 4


@settings(max_examples=200)
@given(n_ticks=st.integers(1, 20), lost=st.sets(st.integers(0, 19)), lag=st.integers(1, 4))
def test_a_late_load_never_shifts_the_pairing(n_ticks: int, lost: set[int], lag: int) -> None:
    """Loads lost for some ticks: every tick is still returned once, in order, stamps agreeing."""
    clock = DriverClock()
    sync = supervisor_like(clock)
    out = []
    for k in range(n_ticks):
        sync.push("theta", f"theta{k}", clock.publish(k))
        if k not in lost:
            sync.push("load", f"load{k}", k * T_S_NS)
        sync.push("a_b", f"a_b{k}")
        while (tick := sync.pop() or sync.pop_stale(lag)) is not None:
            out.append(tick)
    stamps = [t.stamp_ns for t in out]
    assert stamps == sorted(set(stamps)) and all(s % T_S_NS == 0 for s in stamps)
    for t in out:
        k = t.stamp_ns // T_S_NS
        assert t.values["theta"] == f"theta{k}"
        assert ("load" in t.stale) == (k in lost) and t.values.get("load", f"load{k}") == f"load{k}"
