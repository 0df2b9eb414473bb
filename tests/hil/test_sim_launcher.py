"""The simulated Uno launcher itself, with its own small AVR test program (hil/sim/tests)."""

from __future__ import annotations

import os
import time

import pytest
import serial

from hil import sim

pytestmark = pytest.mark.hil

PINS = sim.PinMap(servos=("B1",), buttons={"stop": "D2"}, lcd=("C0", "C1", "C2", "C3", "C4", "C5"))


@pytest.fixture(scope="module")
def test_elf():
    sim._make(sim.SIM_DIR, "testfw")
    return sim.SIM_DIR / "build" / "blink_echo.elf"


@pytest.fixture
def uno(test_elf):
    with sim.SimulatedUno(test_elf, PINS) as u:
        yield u


def test_two_launchers_report_their_own_pty_and_make_no_fixed_link(test_elf):
    before = os.path.lexists("/tmp/simavr-uart0") and os.readlink("/tmp/simavr-uart0")
    with sim.SimulatedUno(test_elf, PINS) as a, sim.SimulatedUno(test_elf, PINS) as b:
        assert a.port != b.port and a.port.startswith("/dev/pts/")
        for u in (a, b):
            with serial.Serial(u.port, 250000, timeout=2) as s:
                assert s.read_until(b"\n").startswith(b"HI")
                s.write(b"ping")
                assert s.read(4) == b"ping"
    after = os.path.lexists("/tmp/simavr-uart0") and os.readlink("/tmp/simavr-uart0")
    assert before == after


def test_opening_the_pty_resets_the_chip_like_dtr(uno):
    uno.run_for(0.05)
    with serial.Serial(uno.port, 250000, timeout=2) as s:
        assert s.read_until(b"\n") == b"HI 2\n"  # MCUSR = EXTRF: external reset
    assert len(uno.sync_events().resets) == 1


def test_reset_command_restarts_the_firmware(uno):
    with serial.Serial(uno.port, 250000, timeout=2) as s:
        assert s.read_until(b"\n") == b"HI 2\n"
        uno.reset()
        assert s.read_until(b"\n") == b"HI 2\n"


def test_pulse_widths_are_measured_from_the_pin_edges_in_cycles(uno):
    uno.run_for(0.25)
    pulses = uno.pulses(0)
    assert len(pulses) >= 10
    # 1500 us and 20 ms at 16 MHz, to the cycle or two of interrupt latency
    assert abs(pulses[:, 1] - 1500 * 16).max() <= 2
    assert abs(pulses[1:, 0] - pulses[:-1, 0] - 20000 * 16).max() <= 2


def test_bytes_enter_the_chip_one_byte_time_apart_and_are_logged(uno):
    with serial.Serial(uno.port, 250000, timeout=2) as s:
        s.read_until(b"\n")
        s.write(bytes(range(200)))
        assert s.read(200) == bytes(range(200))
    rx = uno.sync_events().rx
    assert [b for _, b in rx] == list(range(200))
    gaps = {b[0] - a[0] for a, b in zip(rx, rx[1:])}
    # 10 bits at 250000 baud = 40 us = 640 cycles (a timer fires on an instruction boundary)
    assert min(gaps) >= 630


def test_pressing_the_stop_button_drives_the_pin(uno):
    uno.run_for(0.1)
    at = uno.press("stop")
    uno.run_for(0.1)
    assert len(uno.pulses(0, since=at)) == 0
    at = uno.release("stop")
    uno.run_for(0.1)
    assert len(uno.pulses(0, since=at)) >= 4


def test_lcd_text_is_read_from_the_hd44780_part_also_after_a_reset(uno):
    uno.run_for(0.1)
    assert uno.lcd() == ("LCD OK".ljust(16), "1".ljust(16))  # power-on: MCUSR = PORF
    uno.reset()
    uno.run_for(0.1)
    assert uno.lcd() == ("LCD OK".ljust(16), "2".ljust(16))


def test_emulated_time_is_paced_to_real_time(uno):
    c0, t0 = uno.cycle(), time.monotonic()
    time.sleep(0.5)
    c1, t1 = uno.cycle(), time.monotonic()
    # never faster than real time (a loaded machine may only make it slower)
    assert (c1 - c0) / sim.F_CPU_HZ <= (t1 - t0) * 1.05 + 0.01


def test_unknown_control_commands_get_a_clear_error(uno):
    with pytest.raises(sim.SimError, match="unknown command"):
        uno.command("dance")
    with pytest.raises(sim.SimError, match="no button"):
        uno.press("nope")


def test_a_missing_firmware_image_is_a_clear_error(tmp_path):
    with pytest.raises(sim.SimError, match="no firmware image"):
        sim.SimulatedUno(tmp_path / "none.elf", PINS)


def test_bytes_can_be_injected_into_the_uart_at_an_exact_cycle(uno):
    with serial.Serial(uno.port, 250000, timeout=2) as s:
        s.read_until(b"\n")
        at = uno.cycle() + 1_600_000  # 0.1 s ahead: the control round trip may take ms
        uno.inject(at, b"xyz")
        assert s.read(3) == b"xyz"  # the echo program answers as for bytes from the pty
    rx = [e for e in uno.sync_events().rx if e[1] in b"xyz"]
    assert [b for _, b in rx] == list(b"xyz")
    assert abs(rx[0][0] - at) <= 8 and rx[1][0] - rx[0][0] >= 630
    with pytest.raises(sim.SimError, match="already past"):
        uno.inject(1, b"x")
