"""The simulated Uno: the real firmware image in simavr, driven through the `uno_sim` launcher.

The launcher (`uno_sim.c` beside this file, built by `make -C hil/sim`) runs the firmware ELF as
an ATmega328P at 16 MHz paced to real time, bridges UART0 to a pty of its own (the path is read
from its first line, never from /tmp/simavr-uart0), resets the chip when the pty is opened (the
Uno's DTR auto-reset), and logs servo pin edges and UART bytes with cycle timestamps to an event
file. This module starts it, reads that file and turns edges into pulse widths.
"""

from __future__ import annotations

import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

F_CPU_HZ = 16_000_000
REPO = Path(__file__).resolve().parents[2]
SIM_DIR = Path(__file__).resolve().parent
LAUNCHER = SIM_DIR / "build" / "uno_sim"
FIRMWARE_DIR = REPO / "firmware"
EMULATOR_NICE = -10  # where allowed: the launcher paces a real-time chip


class SimError(RuntimeError):
    """The simulated Uno could not be built, started or driven."""


@dataclass(frozen=True)
class PinMap:
    """Where the firmware's servos, buttons and LCD sit (firmware/README.md, "Pin map")."""

    servos: tuple[str, ...]  # channel order: joints 1..6, then the gripper
    buttons: dict[str, str] = field(default_factory=dict)  # name -> pin, active low
    lcd: tuple[str, ...] | None = None  # RS, E, D4, D5, D6, D7


def _pin(avr_pin: str) -> str:
    """ "PD4" -> "D4" (the launcher's spelling: port letter and bit)."""
    avr_pin = avr_pin.strip()
    if (
        len(avr_pin) != 3
        or avr_pin[0] != "P"
        or avr_pin[1] not in "BCD"
        or not avr_pin[2].isdigit()
    ):
        raise SimError(f"cannot read AVR pin {avr_pin!r} (want e.g. PD4)")
    return avr_pin[1:]


def firmware_pin_map(firmware_dir: Path = FIRMWARE_DIR) -> PinMap:
    """The pin map the firmware documents: servos from limits.csv (channel order), the STOP and
    ARM buttons and the LCD from the "Pin map" table of firmware/README.md."""
    from hil.protocol import load_limits

    servos = tuple(_pin(j.pin) for j in load_limits(firmware_dir / "limits.csv"))
    readme = firmware_dir / "README.md"
    try:
        text = readme.read_text()
    except OSError as e:
        raise SimError(f"cannot read the pin map in {readme}: {e}") from None
    table: dict[str, str] = {}
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 2 and cells[1].startswith("P") and len(cells[1]) == 3:
            table[cells[0].lower()] = cells[1]
    try:
        buttons = {"stop": _pin(table["stop button"]), "arm": _pin(table["arm button"])}
        lcd = tuple(_pin(table[f"lcd {n}"]) for n in ("rs", "e", "d4", "d5", "d6", "d7"))
    except KeyError as e:
        raise SimError(f"{readme} has no pin for {e.args[0]!r} in its Pin map") from None
    return PinMap(servos=servos, buttons=buttons, lcd=lcd)


def firmware_elf(firmware_dir: Path = FIRMWARE_DIR) -> Path:
    """Build the firmware (make -C firmware, a no-op when up to date) and return its ELF.
    ESACO_FIRMWARE_ELF names another image to run instead (no build)."""
    override = os.environ.get("ESACO_FIRMWARE_ELF")
    if override:
        if not Path(override).is_file():
            raise SimError(f"ESACO_FIRMWARE_ELF={override}: no such file")
        return Path(override)
    if not (firmware_dir / "Makefile").exists():
        raise SimError(f"no {firmware_dir}/Makefile: the firmware is not there to build")
    _make(firmware_dir)
    elf = firmware_dir / "build" / "esaco.elf"
    if not elf.is_file():
        raise SimError(f"make -C {firmware_dir} built no {elf}")
    return elf


def _make(directory: Path, *targets: str) -> None:
    if shutil.which("make") is None:
        raise SimError("make is not installed (run ./dev.sh setup)")
    r = subprocess.run(
        ["make", "-s", "-C", str(directory), *targets], capture_output=True, text=True
    )
    if r.returncode != 0:
        tail = (r.stderr or r.stdout).strip().splitlines()[-5:]
        raise SimError(f"make -C {directory} failed: " + " | ".join(tail))


def build_launcher() -> Path:
    """Build (if stale) and return the launcher binary."""
    _make(SIM_DIR)
    return LAUNCHER


@dataclass
class Events:
    """What the launcher logged, parsed: everything in cycles."""

    edges: dict[int, list[tuple[int, int]]] = field(default_factory=dict)  # ch -> [(cycle, level)]
    rx: list[tuple[int, int]] = field(default_factory=list)  # bytes fed to the chip
    tx: list[tuple[int, int]] = field(default_factory=list)  # bytes the chip sent
    resets: list[tuple[int, int]] = field(default_factory=list)  # (cycle, MCUSR cause)
    buttons: list[tuple[int, str, int]] = field(default_factory=list)
    opens: list[tuple[int, int]] = field(default_factory=list)


class SimulatedUno:
    """One running simulated Uno. Use as a context manager; `port` is the pty to open."""

    def __init__(
        self,
        elf: str | os.PathLike,
        pins: PinMap,
        *,
        reset_on_open: bool = True,
        pace: bool = True,
        start_timeout_s: float = 10.0,
    ) -> None:
        self.elf = Path(elf)
        self.pins = pins
        if not self.elf.is_file():
            raise SimError(f"no firmware image at {self.elf}")
        launcher = build_launcher()
        self._lock = threading.Lock()
        self._events = Events()
        self._partial = b""
        self._events_file = None
        self._tmp = tempfile.TemporaryDirectory(prefix="esaco-uno-")
        self.events_path = Path(self._tmp.name) / "events.txt"
        self.log_path = Path(self._tmp.name) / "uno_sim.log"
        cmd = [str(launcher), "--events", str(self.events_path)]
        if pins.servos:
            cmd += ["--servo", ",".join(pins.servos)]
        for name, pin in pins.buttons.items():
            cmd += ["--button", f"{name}={pin}"]
        if pins.lcd:
            cmd += ["--lcd", ",".join(pins.lcd)]
        if not reset_on_open:
            cmd.append("--no-reset-on-open")
        if not pace:
            cmd.append("--no-pace")
        cmd.append(str(self.elf))
        self._log = open(self.log_path, "wb")
        self._proc = subprocess.Popen(
            cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self._log,
            text=True,
            bufsize=1,
        )
        try:
            # like a real board, the emulated one must not fall behind on a busy host
            os.setpriority(os.PRIO_PROCESS, self._proc.pid, EMULATOR_NICE)
        except OSError:
            pass  # not allowed (no root or CAP_SYS_NICE): it runs at the normal priority
        self._lines: queue.Queue[str] = queue.Queue()
        threading.Thread(target=self._read_stdout, daemon=True).start()
        try:
            self.port = self._expect("PTY", start_timeout_s)[0]
            self._expect("READY", start_timeout_s)
        except SimError:
            self.close()
            raise

    # -- control channel ------------------------------------------------------------------------

    def _read_stdout(self) -> None:
        try:
            for line in self._proc.stdout:
                self._lines.put(line)
        except ValueError:
            pass  # closed by close() while waiting for a line
        self._lines.put("")

    def _readline(self, timeout_s: float) -> str:
        try:
            line = self._lines.get(timeout=timeout_s)
        except queue.Empty:
            raise SimError(f"the simulated Uno did not answer within {timeout_s:.0f} s") from None
        if not line:
            self._lines.put("")  # stay at end of file for later callers
            raise SimError("the simulated Uno exited: " + self._log_tail())
        return line.strip()

    def _expect(self, word: str, timeout_s: float) -> list[str]:
        line = self._readline(timeout_s)
        parts = line.split()
        if not parts or parts[0] != word:
            raise SimError(f"the simulated Uno said {line!r}, expected {word}: " + self._log_tail())
        return parts[1:]

    def _log_tail(self) -> str:
        try:
            self._log.flush()
            text = self.log_path.read_text(errors="replace").strip().splitlines()
            return " | ".join(text[-3:]) or "(no output)"
        except OSError:
            return "(no log)"

    def command(self, line: str, timeout_s: float = 5.0) -> list[str]:
        """Send one control line; return the words after OK. Raises SimError on ERR."""
        with self._lock:
            if self._proc.poll() is not None:
                raise SimError("the simulated Uno is not running: " + self._log_tail())
            try:
                self._proc.stdin.write(line + "\n")
                self._proc.stdin.flush()
            except (BrokenPipeError, OSError) as e:
                raise SimError(f"the simulated Uno is gone ({e})") from None
            parts = self._readline(timeout_s).split()
        if not parts or parts[0] != "OK":
            raise SimError(f"simulated Uno: {line!r} -> {' '.join(parts)}")
        return parts[1:]

    def cycle(self) -> int:
        """The chip's current cycle count."""
        return int(self.command("cycle")[0])

    def reset(self) -> int:
        """Reset the chip as the DTR line would; returns the cycle of the reset."""
        return int(self.command("reset")[0])

    def press(self, button: str) -> int:
        return int(self.command(f"press {button}")[0])

    def release(self, button: str) -> int:
        return int(self.command(f"release {button}")[0])

    def inject(self, cycle: int, data: bytes) -> None:
        """Feed `data` into the chip's UART from exactly `cycle` on (one byte time apart),
        bypassing the pty: for latency measurements to the cycle."""
        self.command(f"inject {int(cycle)} {bytes(data).hex()}")

    def lcd(self) -> tuple[str, str]:
        """The two 16-character lines the HD44780 shows."""
        words = self.command("lcd")
        rows = []
        for hexrow in words[1:3]:
            raw = bytes.fromhex(hexrow)
            rows.append("".join(chr(b) if 32 <= b < 127 else "?" for b in raw))
        return rows[0], rows[1]

    def wait_cycle(self, cycle: int, timeout_s: float = 10.0) -> int:
        """Wait until the chip has run past `cycle` (emulated time, not wall time)."""
        deadline = time.monotonic() + timeout_s
        while True:
            now = self.cycle()
            if now >= cycle:
                return now
            if time.monotonic() > deadline:
                raise SimError(f"the simulated Uno did not reach cycle {cycle} (at {now})")
            time.sleep(min(0.05, max(0.001, (cycle - now) / F_CPU_HZ)))

    def run_for(self, seconds: float, timeout_s: float | None = None) -> int:
        """Let `seconds` of emulated time pass."""
        return self.wait_cycle(
            self.cycle() + int(seconds * F_CPU_HZ), timeout_s or 10 + 5 * seconds
        )

    # -- event log ------------------------------------------------------------------------------

    def events(self) -> Events:
        """All events so far (reads what the launcher has written since the last call)."""
        with self._lock:
            if self._events_file is None:
                self._events_file = open(self.events_path, "rb")
            chunk = self._events_file.read()
            data = self._partial + chunk
            lines = data.split(b"\n")
            self._partial = lines.pop()
            ev = self._events
            for raw in lines:
                w = raw.split()
                if not w:
                    continue
                kind = w[0]
                if kind == b"P":
                    ev.edges.setdefault(int(w[2]), []).append((int(w[1]), int(w[3])))
                elif kind == b"R":
                    ev.rx.append((int(w[1]), int(w[2])))
                elif kind == b"T":
                    ev.tx.append((int(w[1]), int(w[2])))
                elif kind == b"X":
                    ev.resets.append((int(w[1]), int(w[2])))
                elif kind == b"B":
                    ev.buttons.append((int(w[1]), w[2].decode(), int(w[3])))
                elif kind == b"O":
                    ev.opens.append((int(w[1]), int(w[2])))
            return ev

    def sync_events(self) -> Events:
        """Events up to now: a control round trip makes the launcher flush its log first."""
        self.cycle()
        return self.events()

    def pulses(self, channel: int, since: int = 0) -> np.ndarray:
        """Pulses on a servo channel as an (N, 2) int array of (rising-edge cycle, width cycles)."""
        edges = self.events().edges.get(channel, [])
        out = []
        rise = None
        for cyc, level in edges:
            if level:
                rise = cyc
            elif rise is not None:
                if rise >= since:
                    out.append((rise, cyc - rise))
                rise = None
        return np.array(out, dtype=np.int64).reshape(-1, 2)

    @classmethod
    def with_firmware(cls, **kw) -> SimulatedUno:
        """The product firmware, built if needed, with its documented pin map."""
        return cls(firmware_elf(), firmware_pin_map(), **kw)

    # -- life cycle -----------------------------------------------------------------------------

    @property
    def running(self) -> bool:
        return self._proc.poll() is None

    def close(self) -> None:
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write("quit\n")
                self._proc.stdin.flush()
                self._proc.wait(timeout=3)
            except (OSError, subprocess.TimeoutExpired):
                self._proc.kill()
                self._proc.wait()
        for f in (self._proc.stdin, self._proc.stdout, self._events_file, self._log):
            if f is not None:
                f.close()
        self._tmp.cleanup()

    def __enter__(self) -> SimulatedUno:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
