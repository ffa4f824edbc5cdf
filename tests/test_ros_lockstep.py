"""The lockstep pairing helper (nbt_common.lockstep): ticks pair whatever the arrival order.

Foreign and malformed stamps: tests/test_lockstep_foreign.py."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nbt_common.lockstep import TickSync, UnknownInput

T_S_NS = 10_000_000
# the supervisor's inputs: stamped sensors of tick k, feedback of tick k-1 (seeded)
STAMPED = ("theta", "p_m")
FEEDBACK = ("a_b", "p_b")
INPUTS = STAMPED + FEEDBACK


def arrivals(n_ticks: int, data: st.DataObject) -> list[tuple[str, int]]:
    """A random interleaving of every input's messages that keeps each topic's own order."""
    pending = {name: list(range(n_ticks)) for name in INPUTS}
    order = []
    while any(pending.values()):
        name = data.draw(st.sampled_from(sorted(n for n, left in pending.items() if left)))
        order.append((name, pending[name].pop(0)))
    return order


@settings(max_examples=300)
@given(n_ticks=st.integers(1, 30), clock_lag=st.integers(0, 3), data=st.data())
def test_ticks_pair_whatever_the_interleaving(n_ticks: int, clock_lag: int, data: st.DataObject) -> None:
    """Real time: every tick's messages in flight at once; the node's clock follows the driver's
    newest tick, up to ``clock_lag`` ticks late (/clock is a topic of its own)."""
    clock = [0]
    sync = TickSync(INPUTS, stamped=STAMPED, seeds={"a_b": "seed", "p_b": "seed"}, tick_ns=T_S_NS,
                    clock_ns=lambda: clock[0])
    ticks = []
    newest = 0
    for name, k in arrivals(n_ticks, data):
        newest = max(newest, k)
        clock[0] = max(0, newest - clock_lag) * T_S_NS
        assert sync.push(name, f"{name}{k}", k * T_S_NS if name in STAMPED else None) is None
        while (tick := sync.pop()) is not None:
            ticks.append(tick)
    clock[0] = newest * T_S_NS  # the late /clock arrives
    while (tick := sync.pop()) is not None:
        ticks.append(tick)
    # tick k: this tick's sensors, the feedback of tick k-1 (the seed at tick 0)
    assert len(ticks) == n_ticks
    for k, tick in enumerate(ticks):
        assert tick.stamp_ns == k * T_S_NS
        assert tick.values == {"theta": f"theta{k}", "p_m": f"p_m{k}",
                               "a_b": f"a_b{k - 1}" if k else "seed", "p_b": f"p_b{k - 1}" if k else "seed"}
    assert sync.resyncs == 0 and sync.overflows == 0 and not sync.dropped
    assert sync.pending("a_b") == 1  # the last feedback waits for the next tick


def test_not_ready_until_every_input_has_its_tick() -> None:
    sync = TickSync(("a", "b"), stamped=("a",), tick_ns=T_S_NS)
    sync.push("a", 1, 0)
    assert not sync.ready() and sync.pop() is None
    sync.push("b", 2)
    tick = sync.pop()
    assert tick is not None and tick.values == {"a": 1, "b": 2} and tick.stamp_ns == 0


def test_a_lost_stamped_message_resyncs_to_the_newest_stamp() -> None:
    sync = TickSync(("x", "y"), stamped=("x", "y"), tick_ns=T_S_NS)
    sync.push("x", "x0", 0)
    sync.push("x", "x1", T_S_NS)
    sync.push("y", "y1", T_S_NS)  # y0 was lost
    tick = sync.pop()
    assert tick is not None and tick.values == {"x": "x1", "y": "y1"} and tick.stamp_ns == T_S_NS
    assert sync.resyncs == 1


def test_overflow_drops_the_oldest_and_counts() -> None:
    sync = TickSync(("x", "y"), depth=3)
    for i in range(5):
        sync.push("x", i)
    sync.push("y", "y")
    tick = sync.pop()
    assert tick is not None and tick.values["x"] == 2 and sync.overflows == 2


def test_reset_reseeds_and_bad_use_raises() -> None:
    sync = TickSync(("x", "fb"), seeds={"fb": 0})
    sync.push("x", 1)
    assert sync.pop() is not None and sync.pending("fb") == 0
    sync.reset()
    assert sync.pending("fb") == 1 and sync.pending("x") == 0
    with pytest.raises(UnknownInput):
        sync.push("nope", 1)
    with pytest.raises(UnknownInput):
        TickSync(("x",), stamped=("y",))
    with pytest.raises(ValueError):
        TickSync(("x",), stamped=("x",), seeds={"x": 0})
    with pytest.raises(ValueError):
        TickSync(("x",), stamped=("x",))  # no t_s: stamps cannot be checked
    stamped = TickSync(("x",), stamped=("x",), tick_ns=T_S_NS)
    with pytest.raises(ValueError):
        stamped.push("x", 1)
