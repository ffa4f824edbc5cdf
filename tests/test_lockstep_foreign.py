"""Foreign and malformed stamps cannot take a tick's slot (nbt_common.lockstep, issue 6 sec. 4).

Another process may publish on a stamped lockstep input with any stamp. The rules: a stamp must
be a tick t_k = k t_s after the last tick stepped (else ``past_stamp``, ``foreign_stamp``), a
tick takes part in pairing once it is within the horizon (the next tick, or the node's clock),
and of two messages for one tick one is kept (``duplicate_stamp``).
"""

from __future__ import annotations

from dataclasses import dataclass

from hypothesis import given, settings
from hypothesis import strategies as st

from nbt_common.lockstep import DUPLICATE, FOREIGN, HISTORY, PAST, TickSync

T_S_NS = 10_000_000


@dataclass(frozen=True)
class Shape:
    """A node's inputs: stamped ones, order-paired ones, and seeded feedback (order-paired)."""

    stamped: tuple[str, ...]
    unstamped: tuple[str, ...] = ()
    seeded: tuple[str, ...] = ()

    @property
    def inputs(self) -> tuple[str, ...]:
        return self.stamped + self.unstamped + self.seeded


SHAPES = {
    "path_planner": Shape(("theta",), ("a_d", "v_d", "f_d")),  # one stamped input paired with unstamped ones
    "model_sensors": Shape(("joints", "imu")),
    "model_commands": Shape(("p_t",)),  # complete as soon as one message arrives
    "supervisor": Shape(("theta", "p_m", "load_lf"), seeded=("a_b", "p_b")),
}


def foreign_stamp(k: int) -> st.SearchStrategy[int]:
    """Stamps another process might send while tick k is awaited: near ticks, between ticks,
    far away, negative, the int64 range. Before the first step (k = 0) the tick after the first
    is awaited too (TickSync: a node may start one tick late), so a foreign message there could
    be taken for the first tick: left out at k = 0, a known start-up limitation."""
    near = st.tuples(st.integers(-3, 8), st.sampled_from([0, 0, 1, T_S_NS // 2, T_S_NS - 1]))
    return st.one_of(
        near.map(lambda n: (k + n[0]) * T_S_NS + n[1]).filter(lambda s: k > 0 or s != T_S_NS),
        st.integers(2000, 10**9).map(lambda n: n * T_S_NS),
        st.integers(-(2**63), 2**63 - 1),
    )


@settings(max_examples=200, deadline=None)
@given(shape_name=st.sampled_from(sorted(SHAPES)), n_ticks=st.integers(1, 15), data=st.data())
def test_foreign_stamps_never_slip_or_stall_the_lockstep(shape_name: str, n_ticks: int, data: st.DataObject) -> None:
    """Lockstep: the driver publishes tick k (clock t_k) once tick k-1 is answered; tick k's
    messages arrive in any order, foreign messages with any stamp and validity in between.
    Every tick comes out once, in order (a foreign message may complete a tick before its real
    messages, even the next tick's: then it comes out early); order-paired inputs carry their
    own tick's value; a stamped input carries the message kept for its tick (the newest valid
    one, else the newest stand-in)."""
    shape = SHAPES[shape_name]
    clock = [0]
    sync = TickSync(shape.inputs, stamped=shape.stamped, seeds={n: "seed" for n in shape.seeded}, tick_ns=T_S_NS,
                    clock_ns=lambda: clock[0])
    ticks = []
    kept: dict[tuple[str, int], tuple[str, bool]] = {}
    for k in range(n_ticks):
        clock[0] = k * T_S_NS
        real = [(n, f"{n}{k}") for n in shape.stamped + shape.unstamped]
        real += [(n, f"{n}{k - 1}") for n in shape.seeded if k > 0]  # feedback of tick k-1
        order = data.draw(st.permutations(real), label=f"tick {k} order")
        foreign = data.draw(st.lists(st.tuples(st.sampled_from(shape.stamped), foreign_stamp(k), st.booleans()),
                                     max_size=6), label=f"tick {k} foreign")
        slots = data.draw(st.lists(st.integers(0, len(order)), min_size=len(foreign), max_size=len(foreign)))
        arrivals = [(n, v, k * T_S_NS if n in shape.stamped else None, True) for n, v in order]
        for (name, stamp, valid), at in sorted(zip(foreign, slots), key=lambda f: f[1], reverse=True):
            arrivals.insert(at, (name, f"foreign {name} {stamp} {valid}", stamp, valid))
        for name, value, stamp, valid in arrivals:
            if sync.push(name, value, stamp, valid=valid) in (None, DUPLICATE) and stamp is not None:
                old = kept.get((name, stamp))
                if old is None or valid or not old[1]:  # the keep rule
                    kept[(name, stamp)] = (value, valid)
            while (tick := sync.pop()) is not None:
                ticks.append(tick)
        assert ticks and ticks[-1].stamp_ns >= k * T_S_NS, f"tick {k} stalled"
    assert [t.stamp_ns for t in ticks] == [k * T_S_NS for k in range(len(ticks))] and len(ticks) >= n_ticks
    for k, tick in enumerate(ticks[:n_ticks]):
        assert not tick.stale
        for name in shape.unstamped:
            assert tick.values[name] == f"{name}{k}"
        for name in shape.seeded:
            assert tick.values[name] == (f"{name}{k - 1}" if k else "seed")
        for name in shape.stamped:
            assert tick.values[name] == kept[(name, k * T_S_NS)][0]
    assert sync.resyncs == 0 and sync.overflows == 0


@settings(max_examples=100, deadline=None)
@given(n_ticks=st.integers(1, 15), data=st.data())
def test_a_stand_in_never_wins_over_a_real_value(n_ticks: int, data: st.DataObject) -> None:
    """Rejected foreign messages (stand-ins) with any stamps arrive before, between and after a
    tick's real messages; the node drains after the tick's burst (a busy node): every tick
    carries exactly its real values, whatever the order."""
    shape = SHAPES["supervisor"]
    clock = [0]
    sync = TickSync(shape.inputs, stamped=shape.stamped, seeds={n: "seed" for n in shape.seeded}, tick_ns=T_S_NS,
                    clock_ns=lambda: clock[0])
    out = []
    for k in range(n_ticks):
        clock[0] = k * T_S_NS
        arrivals = [(n, f"{n}{k}", k * T_S_NS, True) for n in data.draw(st.permutations(shape.stamped))]
        foreign = data.draw(st.lists(st.tuples(st.integers(0, len(arrivals)), st.sampled_from(shape.stamped),
                                               foreign_stamp(k)), max_size=6))
        for at, name, stamp in sorted(foreign, key=lambda f: f[0], reverse=True):
            arrivals.insert(at, (name, "foreign", stamp, False))
        for name, value, stamp, valid in arrivals:
            sync.push(name, value, stamp, valid=valid)
        while (tick := sync.pop()) is not None:
            out.append(tick)
        for name in shape.seeded:  # the steering's feedback of tick k
            sync.push(name, f"{name}{k}")
    assert [t.stamp_ns for t in out] == [k * T_S_NS for k in range(n_ticks)]
    for k, tick in enumerate(out):
        assert all(tick.values[n] == f"{n}{k}" for n in shape.stamped)


def path_planner_sync(clock: list[int], first_tick_ns: int = 0) -> TickSync:
    shape = SHAPES["path_planner"]
    return TickSync(shape.inputs, stamped=shape.stamped, tick_ns=T_S_NS, first_tick_ns=first_tick_ns,
                    clock_ns=lambda: clock[0])


def push_tick(sync: TickSync, k: int) -> None:
    sync.push("theta", f"theta{k}", k * T_S_NS)
    for name in SHAPES["path_planner"].unstamped:
        sync.push(name, f"{name}{k}")


def test_each_kind_of_impossible_stamp_is_refused_and_counted() -> None:
    clock = [5 * T_S_NS]
    sync = path_planner_sync(clock, first_tick_ns=2 * T_S_NS)
    assert sync.push("theta", "x", T_S_NS) == HISTORY  # before the first tick (a restart)
    assert sync.push("theta", "x", 2 * T_S_NS + 1) == FOREIGN  # between two ticks
    assert sync.push("theta", "x", (5 + 1000 + 1) * T_S_NS + 0) == FOREIGN  # beyond what a FIFO holds
    assert sync.push("theta", "x", -T_S_NS) == HISTORY
    push_tick(sync, 2)
    assert sync.pop().stamp_ns == 2 * T_S_NS
    assert sync.push("theta", "x", 2 * T_S_NS) == PAST  # the tick was stepped
    assert sync.push("theta", "theta3", 3 * T_S_NS) is None
    assert sync.push("theta", "foreign", 3 * T_S_NS, valid=False) == DUPLICATE
    assert dict(sync.dropped) == {HISTORY: 2, FOREIGN: 2, PAST: 1, DUPLICATE: 1}
    for name in SHAPES["path_planner"].unstamped:
        sync.push(name, f"{name}3")
    assert sync.pop().values["theta"] == "theta3"  # the stand-in did not replace the valid message


def test_a_tick_beyond_the_horizon_waits_for_the_clock() -> None:
    """A foreign theta for tick 5 cannot pair with tick 0's order-paired inputs; once the
    clock and the ticks reach t_5, the real message of tick 5 replaces it."""
    clock = [0]
    sync = path_planner_sync(clock)
    assert sync.push("theta", "foreign", 5 * T_S_NS) is None  # a tick, but not awaited yet
    for name in SHAPES["path_planner"].unstamped:
        sync.push(name, f"{name}0")
    assert sync.pop() is None and sync.pending("theta") == 1
    sync.push("theta", "theta0", 0)
    assert sync.pop().values == {"theta": "theta0", "a_d": "a_d0", "v_d": "v_d0", "f_d": "f_d0"}
    for k in range(1, 6):
        clock[0] = k * T_S_NS
        push_tick(sync, k)
        tick = sync.pop()
        assert tick.stamp_ns == k * T_S_NS and tick.values["theta"] == f"theta{k}" and tick.values["v_d"] == f"v_d{k}"
    assert sync.dropped[DUPLICATE] == 1


def test_a_tick_nobody_published_is_passed_once_the_clock_is_beyond_it() -> None:
    """The model skipped tick 2 (its producers never published it): the path planner's next
    theta is tick 3, awaited once the driver's clock has moved on (after its deadline)."""
    clock = [0]
    sync = path_planner_sync(clock)
    for k in (0, 1):
        clock[0] = k * T_S_NS
        push_tick(sync, k)
        assert sync.pop().stamp_ns == k * T_S_NS
    clock[0] = 2 * T_S_NS
    push_tick(sync, 3)  # its messages arrive before this node's /clock message of t_3
    assert sync.pop() is None
    clock[0] = 3 * T_S_NS
    tick = sync.pop()
    assert tick.stamp_ns == 3 * T_S_NS and tick.values["a_d"] == "a_d3"


def test_a_restarted_node_works_through_the_backlog_before_its_first_clock() -> None:
    """--first-tick-ns t_j, the peers' transient_local history delivers t_j ... t_j+49 before the
    first /clock message (the node's clock still reads 0): every tick is stepped in order."""
    clock = [0]
    j = 300
    sync = path_planner_sync(clock, first_tick_ns=j * T_S_NS)
    sync.push("theta", "old", (j - 1) * T_S_NS)
    stamps = []
    for k in range(j, j + 50):
        push_tick(sync, k)
        while (tick := sync.pop()) is not None:
            stamps.append(tick.stamp_ns)
    assert stamps == [k * T_S_NS for k in range(j, j + 50)] and sync.dropped[HISTORY] == 1


def test_foreign_future_ticks_do_not_make_a_live_input_look_stale() -> None:
    """The supervisor's loads hold foreign messages for 20 future ticks while its body angle is
    on time: no input is given up (pop_stale counts ticks within the horizon only)."""
    shape = SHAPES["supervisor"]
    clock = [0]
    sync = TickSync(shape.inputs, stamped=shape.stamped, seeds={n: "seed" for n in shape.seeded}, tick_ns=T_S_NS,
                    clock_ns=lambda: clock[0])
    for dk in range(1, 21):
        assert sync.push("load_lf", "foreign", dk * T_S_NS) is None
    sync.push("load_lf", "load0", 0)
    sync.push("p_m", "p_m0", 0)
    assert sync.pop_stale(3) is None and sync.pop() is None  # waiting for theta0, on time
    sync.push("theta", "theta0", 0)
    assert sync.pop().values["load_lf"] == "load0"


def test_an_overflowing_fifo_drops_its_newest_tick_when_that_is_not_awaited() -> None:
    clock = [0]
    sync = TickSync(("theta", "a_d"), stamped=("theta",), depth=3, tick_ns=T_S_NS, clock_ns=lambda: clock[0])
    sync.push("theta", "theta0", 0)
    for dk in (3, 2, 4):
        sync.push("theta", f"foreign{dk}", dk * T_S_NS)
    assert sync.overflows == 1 and sync.pending("theta") == 3
    sync.push("a_d", "a_d0")
    assert sync.pop().values["theta"] == "theta0"
    clock[0] = 4 * T_S_NS
    assert sync.push("theta", "theta4", 4 * T_S_NS) is None  # tick 4's element was the one dropped


def test_a_foreign_next_tick_waiting_before_the_step_is_not_taken_for_it() -> None:
    """The model's P_T input (complete with one message): a foreign P_T for t_1 arrives during
    tick 0. Once tick 0 is stepped it does not count as tick 1 (it came before that step): no
    command goes out for t_1 before the driver has published t_1, and the real P_T of t_1
    replaces it."""
    clock = [0]
    sync = TickSync(("p_t",), stamped=("p_t",), tick_ns=T_S_NS, clock_ns=lambda: clock[0])
    assert sync.push("p_t", "foreign", T_S_NS) is None
    sync.push("p_t", "p_t0", 0)
    assert sync.pop().values["p_t"] == "p_t0"
    assert sync.pop() is None  # not before the clock reaches t_1
    clock[0] = T_S_NS
    assert sync.push("p_t", "p_t1", T_S_NS) == DUPLICATE
    assert sync.pop().values["p_t"] == "p_t1"
