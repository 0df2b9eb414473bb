"""The board's actuator profile: one source for servo calibration, pins and the board's limits.

The profile is `firmware/limits.csv` (one row per servo channel: joint range, speed limit, pulse
calibration, AVR pin), read as data by every side: this module (SI units inside), the host's
codec (`hil.protocol.load_limits`), the firmware's host tests, and the firmware's compiled table,
`firmware/joint_table.h`, which is generated from it here (`python -m core.arm.actuators`; a test
fails when the committed header differs from what the CSV gives).

An arm file names its profile (`actuators = "../../firmware/limits.csv"`, relative to the arm
file); `limited(arm, profile)` is the arm with the tighter of the two sets of limits, which is
what the pipeline times with, so the plan's `duration_s` and `energy_j` are the board's.
"""

from __future__ import annotations

import csv
import math
import sys
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DEFAULT_PROFILE = REPO / "firmware" / "limits.csv"
HEADER = REPO / "firmware" / "joint_table.h"
SERVO_FRAME_S = 0.020  # the board's servo frame (firmware/config.h SERVO_FRAME_MS)
ANGLE_STEP = math.radians(0.1)  # the board's angle unit: a deci-degree
# The board checks |delta ddeg| * 1000 <= max_speed_ddeg_s * dur_ms on rounded targets; rounding
# two ends to a deci-degree can add 0.1 deg to a frame's step, so timing keeps that much below.
ROUNDING_SPEED = ANGLE_STEP / SERVO_FRAME_S  # rad/s


class ProfileError(ValueError):
    """A profile that cannot be read or does not fit its arm; one line naming file and key."""


@dataclass(frozen=True)
class Actuator:
    """One servo channel (SI: rad, rad/s; pulses in microseconds)."""

    joint: str
    index: int
    lo: float
    hi: float
    max_speed: float
    centre_us: float
    us_per_rad: float
    min_us: float
    max_us: float
    pin: str  # AVR pin, e.g. "PD4"

    def angle_of(self, width_us):
        """Joint angle (rad) for a measured pulse width (us); numpy arrays work too."""
        return (width_us - self.centre_us) / self.us_per_rad


@dataclass(frozen=True)
class ActuatorProfile:
    source: str
    channels: tuple[Actuator, ...]  # joints q1..q6, then the gripper

    @property
    def joints(self) -> tuple[Actuator, ...]:
        return self.channels[:6]

    def angles_of(self, width_us):
        """(F, 6 or 7) pulse widths -> joint angles (rad), channel by channel."""
        import numpy as np

        w = np.asarray(width_us, dtype=float)
        return np.column_stack([self.channels[j].angle_of(w[:, j]) for j in range(w.shape[1])])


_COLUMNS = (
    "joint", "index", "min_deg", "max_deg", "max_speed_deg_s", "centre_us", "us_per_deg",
    "min_us", "max_us", "pin",
)  # fmt: skip


def load_profile(path: str | Path = DEFAULT_PROFILE) -> ActuatorProfile:
    p = Path(path).resolve()
    return _load(str(p), p.stat().st_mtime_ns if p.exists() else 0)


@lru_cache(maxsize=8)
def _load(path: str, _mtime: int) -> ActuatorProfile:
    from core.mesh import file_problem

    why = file_problem(Path(path), "an actuator profile", 1 << 20)
    if why is not None:  # a FIFO would block, a device never end
        raise ProfileError(f"{path}: {why}")
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        raise ProfileError(f"{path}: cannot be read: {e.strerror}") from None
    chans = []
    for n, r in enumerate(rows, start=2):
        missing = [c for c in _COLUMNS if not (r.get(c) or "").strip()]
        if missing:
            raise ProfileError(f"{path}: line {n}: missing {', '.join(missing)}")
        try:
            chans.append(
                Actuator(
                    joint=r["joint"].strip(),
                    index=int(r["index"]),
                    lo=math.radians(float(r["min_deg"])),
                    hi=math.radians(float(r["max_deg"])),
                    max_speed=math.radians(float(r["max_speed_deg_s"])),
                    centre_us=float(r["centre_us"]),
                    us_per_rad=float(r["us_per_deg"]) * 180.0 / math.pi,
                    min_us=float(r["min_us"]),
                    max_us=float(r["max_us"]),
                    pin=r["pin"].strip(),
                )
            )
        except ValueError as e:
            raise ProfileError(f"{path}: line {n}: {e}") from None
        c = chans[-1]
        nums = (c.lo, c.hi, c.max_speed, c.centre_us, c.us_per_rad, c.min_us, c.max_us)
        if not all(math.isfinite(v) and abs(v) <= 1e6 for v in nums):  # NaN passes no range
            raise ProfileError(f"{path}: line {n}: every number must be finite (within ±1e6)")
    chans.sort(key=lambda c: c.index)
    if [c.index for c in chans] != list(range(7)):
        raise ProfileError(f"{path}: index: must be 0..6 (q1..q6 and the gripper), one row each")
    return ActuatorProfile(path, tuple(chans))


def profile_of(arm) -> ActuatorProfile | None:
    """The profile the arm file names (`actuators`), or None for an arm with no board."""
    if not getattr(arm, "actuators", ""):
        return None
    return load_profile(arm.actuators)


def mismatches(arm, profile: ActuatorProfile) -> list[str]:
    """Why the profile does not fit the arm (empty: it fits). The arm's joints drive the board's
    first channels, in order (an arm with fewer joints than the board leaves the others at rest,
    `hold`). The board may be stricter than the arm, never looser: a range outside the arm's
    would let the board drive a joint past its stop."""
    out = []
    if arm.dof > len(profile.joints):
        return [
            f"{profile.source}: the arm has {arm.dof} joints, the board drives "
            f"{len(profile.joints)}"
        ]
    for i, c in enumerate(profile.joints[: arm.dof]):
        lo, hi = float(arm.lower[i]), float(arm.upper[i])
        where = f"{profile.source}: {c.joint}"
        if c.joint != f"q{i + 1}":
            out.append(f"{where}: row {i} must be joint q{i + 1}")
        if not (c.lo >= lo - 1e-9 and c.hi <= hi + 1e-9):  # fail closed on NaN
            out.append(
                f"{where}: range [{math.degrees(c.lo):g}, {math.degrees(c.hi):g}] deg is wider "
                f"than the arm's {arm.joint_names[i]} [{math.degrees(lo):g}, "
                f"{math.degrees(hi):g}] ({arm.source})"
            )
        for end in (c.lo, c.hi):
            us = c.centre_us + end * c.us_per_rad
            if not c.min_us - 1e-6 <= us <= c.max_us + 1e-6:
                out.append(
                    f"{where}: {math.degrees(end):g} deg needs {us:.1f} us, outside the pulse "
                    f"clamp [{c.min_us:g}, {c.max_us:g}]"
                )
        if not c.max_speed > ROUNDING_SPEED:
            out.append(f"{where}: max_speed_deg_s must exceed {math.degrees(ROUNDING_SPEED):g}")
    for c in profile.joints[arm.dof :]:
        if not c.lo <= 0.0 <= c.hi:
            out.append(f"{profile.source}: {c.joint}: a channel the arm leaves at rest (at 0 deg) "
                       "must have 0 in its range")  # fmt: skip
    return out


def hold(arm, profile: ActuatorProfile) -> tuple[float, ...]:
    """The angles (rad) of the board's joint channels beyond the arm's joints: at rest, 0."""
    return tuple(0.0 for _ in profile.joints[arm.dof :])


def limited(arm, profile: ActuatorProfile | None):
    """The arm with the tighter of its own and the board's limits (range and speed); the speed
    is kept `ROUNDING_SPEED` below the board's so the rounded targets pass its check."""
    if profile is None:
        return arm
    bad = mismatches(arm, profile)
    if bad:
        raise ProfileError(bad[0])
    ch = profile.joints[: arm.dof]
    return arm.with_limits(
        [max(float(lo), c.lo) for lo, c in zip(arm.lower, ch)],
        [min(float(hi), c.hi) for hi, c in zip(arm.upper, ch)],
        [min(float(v), c.max_speed - ROUNDING_SPEED) for v, c in zip(arm.max_speed, ch)],
    )


# -- the firmware's compiled table ------------------------------------------------------------


def _port_bit(pin: str) -> tuple[str, int]:
    if len(pin) != 3 or pin[0] != "P" or pin[1] not in "BCD" or not pin[2].isdigit():
        raise ProfileError(f"pin {pin!r}: want an AVR pin such as PD4")
    return pin[1], int(pin[2])


def c_header(profile: ActuatorProfile) -> str:
    """The text of firmware/joint_table.h for a profile."""
    rows, slot_d, slot_b = [], [], []
    mask = {"B": 0, "C": 0, "D": 0}
    for c in profile.channels:
        port, bit = _port_bit(c.pin)
        mask[port] |= 1 << bit
        slot_d.append(f"_BV({bit})" if port == "D" else "0")
        slot_b.append(f"_BV({bit})" if port == "B" else "0")
        vals = (
            round(math.degrees(c.lo) * 10),
            round(math.degrees(c.hi) * 10),
            round(math.degrees(c.max_speed) * 10),
            round(c.centre_us),
            round(c.us_per_rad * math.pi / 180.0 * 100),
            round(c.min_us),
            round(c.max_us),
        )
        cells = ", ".join(f"{v:5d}" for v in vals)
        rows.append(f"    /* {c.joint:<7} */ {{{cells} }}, \\")
    if mask["C"]:
        raise ProfileError(f"{profile.source}: pin: servos on port C are not supported")
    slot_d.append("0")  # the eighth slot is the gap to the end of the frame
    slot_b.append("0")
    name = Path(profile.source).name
    return "\n".join(
        [
            f"/* joint_table.h - GENERATED from {name} by `python -m core.arm.actuators`;",
            " * do not edit: change the CSV and regenerate (a test compares the two).",
            " * Per channel: min_ddeg, max_ddeg, max_speed_ddeg_s, centre_us, us_per_100deg,",
            " * min_us, max_us. Servo pins: the masks and each slot's port bit. */",
            "#ifndef ESACO_JOINT_TABLE_H",
            "#define ESACO_JOINT_TABLE_H",
            "",
            "#define JOINT_TABLE { \\",
            *rows,
            "}",
            "",
            f"#define SERVO_PORTD_MASK 0x{mask['D']:02X}",
            f"#define SERVO_PORTB_MASK 0x{mask['B']:02X}",
            f"#define SERVO_SLOT_D {{{', '.join(slot_d)}}}",
            f"#define SERVO_SLOT_B {{{', '.join(slot_b)}}}",
            "",
            "#endif",
            "",
        ]
    )


def main(argv: list[str] | None = None) -> int:
    """Write firmware/joint_table.h from firmware/limits.csv (or --check: exit 1 if stale)."""
    args = sys.argv[1:] if argv is None else argv
    try:
        text = c_header(load_profile(DEFAULT_PROFILE))
    except ProfileError as e:
        print(f"esaco: {e}", file=sys.stderr)
        return 2
    if "--check" in args:
        ok = HEADER.exists() and HEADER.read_text() == text
        if not ok:
            print(f"{HEADER} is stale: run python -m core.arm.actuators", file=sys.stderr)
        return 0 if ok else 1
    HEADER.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
