"""The fault-injecting proxy, against the launcher's echo program, and the link through it with
duplicates and delays on top of drops and flips."""

from __future__ import annotations

import itertools
import os
import resource
import time

import numpy as np
import pytest
import serial

from hil import sim
from hil.board import synthetic_trajectory
from hil.proxy import FaultProxy, Faults

pytestmark = pytest.mark.hil

PINS = sim.PinMap(servos=("B1",))


@pytest.fixture(scope="module")
def echo_elf():
    sim._make(sim.SIM_DIR, "testfw")
    return sim.SIM_DIR / "build" / "blink_echo.elf"


def echo_through(proxy_port: str, payload: bytes) -> bytes:
    with serial.Serial(proxy_port, 250000, timeout=0.3) as s:
        s.read_until(b"\n")  # "HI 2": the proxy opened the board only now, which reset it
        s.write(payload)
        got, deadline = b"", time.monotonic() + 5
        while time.monotonic() < deadline:
            chunk = s.read(4096)
            if not chunk and len(got) > 0:
                break
            got += chunk
        return got


def test_the_proxy_drops_and_flips_at_its_rates_and_the_same_seed_gives_the_same_faults(echo_elf):
    payload = bytes(range(256)) * 8
    runs = []
    for _ in range(2):
        with sim.SimulatedUno(echo_elf, PINS) as uno:
            with FaultProxy(uno.port, seed=5, to_board=Faults(drop=0.05, flip=0.02)) as proxy:
                got = echo_through(proxy.port, payload)
                st = proxy.stats.to_board
        runs.append((st.dropped, st.flipped, got))
        assert st.bytes_in == len(payload)
        assert 0.03 < st.dropped / len(payload) < 0.07
        assert 0.01 < st.flipped / len(payload) < 0.03
        assert len(got) == len(payload) - st.dropped  # everything that got through was echoed
    assert runs[0] == runs[1]


def test_duplicates_and_delays_reach_the_board(echo_elf):
    payload = bytes(range(256)) * 4
    with sim.SimulatedUno(echo_elf, PINS) as uno:
        faults = Faults(duplicate=0.02, delay=0.01, delay_max_s=0.05)
        with FaultProxy(uno.port, seed=2, to_board=faults) as proxy:
            got = echo_through(proxy.port, payload)
            st = proxy.stats.to_board
    assert st.duplicated > 0 and st.delayed > 0
    assert len(got) == len(payload) + st.duplicated


def test_segments_survive_duplicates_delays_drops_and_flips_once_each_in_order(rig):
    t, q = synthetic_trajectory(4.0, 0.04, amplitude_deg=20.0, seed=9)
    faults = Faults(drop=0.01, flip=0.001, duplicate=0.01, delay=0.002, delay_max_s=0.03)
    with FaultProxy(rig.port, seed=3, to_board=faults, to_host=faults) as proxy:
        board = rig.connect(proxy.port)
        try:
            board.arm(np.zeros(6), 45.0)
            before = board.status()
            rep = board.stream(t, q, 45.0)
            st = board.status()
        finally:
            board.close()
    assert proxy.stats.to_board.duplicated > 0 and proxy.stats.to_host.delayed > 0
    assert st.segments_queued - before.segments_queued == rep.segments == len(t) - 1
    assert st.segments_executed - before.segments_executed == rep.segments
    assert st.segment_id == rep.last_id and st.state_name == "IDLE"
    assert st.q_ddeg[:6] == tuple(round(v * 10) for v in q[-1])


def _realtime_allowed() -> bool:
    return os.geteuid() == 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] > 0


def test_the_proxy_is_a_real_time_process_of_its_own_that_forwards_while_the_host_holds_its_gil(
    echo_elf,
):
    # The proxy stands for the wire: no stall of the host process (a garbage collection, a long
    # C call, a descheduled thread holding the GIL) may hold it still. Bytes written to it must
    # reach the chip while this process holds its GIL.
    with sim.SimulatedUno(echo_elf, PINS) as uno, FaultProxy(uno.port, seed=1) as proxy:
        assert proxy.pid != os.getpid()
        policy, prio = proxy.priority()
        if _realtime_allowed():
            assert policy == os.SCHED_RR and prio >= 1
        with serial.Serial(proxy.port, 250000, timeout=0.3) as s:
            s.read_until(b"\n")
            before = uno.cycle()
            s.write(b"\x55" * 8)
            sum(itertools.repeat(1, 100_000_000))  # one C call: the GIL is never let go
            after = uno.cycle()
            got = s.read(8)
        ev = uno.sync_events()
    held = (after - before) / sim.F_CPU_HZ  # emulated: less than wall time when it slips
    arrived = [c for c, b in ev.rx if c >= before and b == 0x55]
    assert held > 0.05  # long enough to tell (an in-process proxy forwards at `after`)
    assert len(arrived) == 8 and got == b"\x55" * 8
    assert arrived[0] - before < (after - before) / 2  # while the GIL was held, not after
