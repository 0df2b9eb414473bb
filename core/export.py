"""Exports of a timed joint trajectory for the tools people replay a plan in.

- `.mod`: an ABB RAPID module for RobotStudio (the IRB 120, whose data the paper's Table 3
  matches): one `jointtarget` per kept sample, `MoveAbsJ` with the time of each move (`\\T`) and a
  `speeddata` from the timed trajectory's TCP speed over that move.
- `.csv`: `t_s` and one column per joint in radians, a header naming the units.
- `.json`: the shape of a ROS 2 `trajectory_msgs/msg/JointTrajectory` (joint names; points with
  positions, velocities, accelerations in rad, rad/s, rad/s^2 and `time_from_start`
  {sec, nanosec}).

The input is a trajectory `(t (N,) s, q (N, n) rad, joint_names)` (`Joints`, or any object with
those three attributes, such as the pipeline's `ArmTrajectory`), or one run of `esaco plan
--json` (docs/architecture.md: `joint_trajectory` with `t_s` and `q_deg`), read by `from_run`.
Every problem is an `ExportError` whose message is one line.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import io
import json
import math
import os
import re
import stat
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMATS = (".mod", ".csv", ".json")

# The paper's D-H joint angles -> the IRB 120's axis angles (ABB's convention): axis_i =
# SIGN_i * (q_i - ZERO_i). ZERO is the paper arm's pose that is ABB's calibration pose (upper arm
# vertical, forearm and tool horizontal, pointing along the base's x); SIGN is +1 where the
# D-H joint axis z_{i-1} points along ABB's positive axis direction there (axes 1 about +z;
# 2, 3, 5 about +y; 4, 6 about +x), -1 where it points against it.
# tests/unit/test_export.py derives both from the arm's FK.
IRB120_ZERO_DEG = (0.0, 90.0, 0.0, 0.0, 0.0, 0.0)
IRB120_SIGN = (1, -1, -1, 1, -1, 1)
# The IRB 120's axis ranges (degrees, from ABB's product specification), checked on export.
IRB120_RANGE_DEG = ((-165, 165), (-110, 110), (-110, 70), (-160, 160), (-120, 120), (-400, 400))
RAPID_ARMS = ("paper-6dof",)  # arms whose joints map to the IRB 120's axes as above
RAPID_TOL_DEG = 0.05  # kept targets: no sample strays farther from the joint-space polyline


class ExportError(ValueError):
    """An export that cannot be made; the message is one line for the user."""


@dataclass(frozen=True, eq=False)
class Joints:
    """A timed joint trajectory: t (N,) s from 0, q (N, n) rad, one name per joint."""

    t: np.ndarray
    q: np.ndarray
    joint_names: tuple[str, ...]
    arm: str | None = None  # the arm's name where known (the RAPID export needs the paper's)
    tcp: np.ndarray | None = None  # (N, 3) m, the tool point in the arm's base frame, if known


def _as_joints(traj) -> Joints:
    if isinstance(traj, Joints):
        return traj
    t = np.asarray(traj.t, dtype=np.float64)
    q = np.asarray(traj.q, dtype=np.float64)
    names = tuple(getattr(traj, "joint_names", ()) or (f"joint{i + 1}" for i in range(q.shape[1])))
    return Joints(t, q, names, getattr(traj, "arm", None), getattr(traj, "tcp", None))


def _check(j: Joints, source: str) -> Joints:
    if j.q.ndim != 2 or j.t.ndim != 1 or len(j.t) != len(j.q) or len(j.t) < 2:
        raise ExportError(f"{source}: the joint trajectory needs at least two samples of t and q")
    if len(j.joint_names) != j.q.shape[1]:
        raise ExportError(f"{source}: {len(j.joint_names)} joint names for {j.q.shape[1]} joints")
    if not (np.all(np.isfinite(j.t)) and np.all(np.isfinite(j.q))):
        raise ExportError(f"{source}: the joint trajectory has a value that is not finite")
    if np.any(np.diff(j.t) < MIN_STEP_S):
        raise ExportError(
            f"{source}: the trajectory's times must increase by at least {MIN_STEP_S:g} s a sample"
        )
    if j.tcp is not None and (np.shape(j.tcp) != (len(j.t), 3) or not np.all(np.isfinite(j.tcp))):
        raise ExportError(f"{source}: tcp_m must be one finite [x, y, z] per sample")
    return j


# Bounds on a run file, checked before and while it is read (docs/limits.md).
MAX_RUN_BYTES = 64 * 1024**2  # `esaco plan --json` writes about 200 bytes a sample
MAX_RUN_NESTING = 32  # arrays and objects nested in each other (a plan's run nests 4 deep)
MAX_SAMPLES = 1_000_000  # samples of one joint trajectory
MAX_JOINTS = 12
MAX_ANGLE_DEG = 3600.0  # |q_deg|
MAX_TIME_S = 1e6  # t_s, from 0
MIN_STEP_S = 1e-5  # t_s increases by at least this (a RAPID move's \T is written to 1 us)
MAX_COORD_M = 1000.0  # |tcp_m|, as for a scenario's coordinates
MAX_RUNS = 100_000  # runs in one file
_RUN_KINDS = (
    (stat.S_ISDIR, "is a directory, not a run file"),
    (stat.S_ISFIFO, "is a FIFO, not a regular file"),
    (stat.S_ISCHR, "is a character device, not a regular file"),
    (stat.S_ISBLK, "is a block device, not a regular file"),
    (stat.S_ISSOCK, "is a socket, not a regular file"),
)


def _read_bounded(p: Path) -> bytes:
    """The bytes of a regular file of at most MAX_RUN_BYTES (opened without blocking: a FIFO
    without a writer would wait forever; a device such as /dev/zero never ends)."""
    try:
        fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ExportError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise ExportError(f"{p}: is a directory, not a run file") from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise ExportError(f"{p}: is a symbolic link loop") from None
        raise ExportError(f"{p}: cannot be read: {e.strerror}") from None
    try:
        mode = os.fstat(fd).st_mode
        for test, why in _RUN_KINDS:
            if test(mode):
                raise ExportError(f"{p}: {why}")
        if not stat.S_ISREG(mode):
            raise ExportError(f"{p}: is not a regular file")
        chunks, size = [], 0
        while size <= MAX_RUN_BYTES:
            b = os.read(fd, min(1 << 20, MAX_RUN_BYTES + 1 - size))
            if not b:
                break
            chunks.append(b)
            size += len(b)
        if size > MAX_RUN_BYTES:
            raise ExportError(
                f"{p}: is larger than {MAX_RUN_BYTES:,} bytes, the most a run file may be"
            )
        return b"".join(chunks)
    except OSError as e:
        raise ExportError(f"{p}: cannot be read: {e.strerror}") from None
    finally:
        os.close(fd)


_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')


def _depth(raw: bytes) -> int:
    """The deepest nesting of arrays and objects in JSON text (strings skipped), counted with
    numpy: json.loads recurses once a level (a RecursionError past about a thousand)."""
    b = np.frombuffer(_STRING.sub(b'""', raw), dtype=np.uint8)
    opens = (b == ord("[")) | (b == ord("{"))
    at = np.flatnonzero(opens | (b == ord("]")) | (b == ord("}")))  # the brackets only
    d = np.cumsum(np.where(opens[at], 1, -1).astype(np.int32))
    return int(d.max(initial=0))


def read_runs(path: str | os.PathLike) -> list[dict]:
    """The runs in a file written by `esaco plan --json` (one object a line), or a JSON object
    or array of objects: a regular file of at most MAX_RUN_BYTES, nested at most
    MAX_RUN_NESTING deep. `from_run` checks each run's keys."""
    p = Path(path)
    raw = _read_bounded(p)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ExportError(f"{p}: is not UTF-8 text (byte {e.start})") from None
    if _depth(raw) > MAX_RUN_NESTING:
        raise ExportError(f"{p}: arrays and objects nested deeper than {MAX_RUN_NESTING} levels")
    try:
        data = json.loads(text)
        runs = data if isinstance(data, list) else [data]
    except json.JSONDecodeError:
        runs = []
        for n, line in enumerate(text.splitlines(), 1):
            if not line.strip():
                continue
            try:
                runs.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise ExportError(f"{p}: line {n}: not JSON ({e.msg})") from None
            except (ValueError, RecursionError) as e:  # an integer of over 4300 digits
                raise ExportError(f"{p}: line {n}: not JSON ({e})") from None
    except (ValueError, RecursionError) as e:
        raise ExportError(f"{p}: not JSON ({e})") from None
    if len(runs) > MAX_RUNS:
        raise ExportError(f"{p}: {len(runs):,} runs; at most {MAX_RUNS:,} are supported")
    if not runs or not all(isinstance(r, dict) for r in runs):
        raise ExportError(f"{p}: holds no plan (expected the output of `esaco plan --json`)")
    return runs


def _is_num(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _numbers(v, n: int | None, bound: float) -> str | None:
    """Why `v` is not a list of `n` finite numbers within ±bound, or None."""
    if not isinstance(v, list):
        return f"must be a list of numbers, got {type(v).__name__}"
    if n is not None and len(v) != n:
        return f"must have {n} numbers, got {len(v)}"
    for x in v:
        if not _is_num(x):
            return f"must hold numbers only, got {_short(x)}"
        if not (math.isfinite(x) and abs(x) <= bound):
            return f"must hold finite numbers within ±{bound:g}, got {_short(x)}"
    return None


def _short(v) -> str:
    r = repr(v)
    return r if len(r) <= 40 else r[:37] + "..."


def check_run(run: dict) -> list[tuple[str, str]]:
    """(key, problem) for every key of a run that is of the wrong type, not finite, out of
    order or of a length that does not agree with the samples; [] for a run `from_run` can
    export. Only the keys the export reads are asked about."""
    out: list[tuple[str, str]] = []
    if not isinstance(run.get("success"), bool):
        out.append(("success", f"must be true or false, got {_short(run.get('success'))}"))
    for k in ("seed",):
        if (
            k in run
            and run[k] is not None
            and not (isinstance(run[k], int) and not isinstance(run[k], bool))
        ):
            out.append((k, f"must be an integer, got {_short(run[k])}"))
    for k in ("message", "arm", "scenario", "algorithm"):
        if run.get(k) is not None and not isinstance(run[k], str):
            out.append((k, f"must be a string, got {_short(run[k])}"))
    for k in ("path_length_cm", "duration_s"):
        v = run.get(k)
        if v is not None and not (_is_num(v) and math.isfinite(v)):
            out.append((k, f"must be a finite number, got {_short(v)}"))
    if out or run.get("success") is not True:
        return out
    jt = run.get("joint_trajectory")
    if jt is None:
        return out
    if not isinstance(jt, dict):
        return [("joint_trajectory", f"must be an object, got {type(jt).__name__}")]
    t, q = jt.get("t_s"), jt.get("q_deg")
    why = _numbers(t, None, MAX_TIME_S) if t is not None else "missing"
    if why is None and not 2 <= len(t) <= MAX_SAMPLES:
        why = f"must have 2 to {MAX_SAMPLES:,} samples, got {len(t):,}"
    if why is None:
        dt = np.diff(np.asarray(t, float))
        if t[0] < 0 or np.any(dt < MIN_STEP_S):
            k = int(np.argmax(dt < MIN_STEP_S)) + 1 if np.any(dt < MIN_STEP_S) else 0
            why = (
                f"must start at 0 or later and increase by at least {MIN_STEP_S:g} s a sample "
                f"(not at sample {k})"
            )
    if why is not None:
        out.append(("joint_trajectory.t_s", why))
    n_samples = len(t) if isinstance(t, list) else None
    n_joints = None
    if not isinstance(q, list):
        out.append(("joint_trajectory.q_deg", "missing" if q is None else "must be a list of rows"))
    elif n_samples is not None and len(q) != n_samples:
        out.append(("joint_trajectory.q_deg", f"has {len(q):,} rows for {n_samples:,} times"))
    elif not q or not isinstance(q[0], list) or not 1 <= len(q[0]) <= MAX_JOINTS:
        out.append(("joint_trajectory.q_deg", f"rows must be lists of 1 to {MAX_JOINTS} angles"))
    else:
        n_joints = len(q[0])
        for i, row in enumerate(q):
            why = _numbers(row, n_joints, MAX_ANGLE_DEG)
            if why is not None:
                out.append((f"joint_trajectory.q_deg[{i}]", why))
                break
    tcp = jt.get("tcp_m")
    if tcp is not None:
        if not isinstance(tcp, list) or (n_samples is not None and len(tcp) != n_samples):
            n = len(tcp) if isinstance(tcp, list) else type(tcp).__name__
            out.append(("joint_trajectory.tcp_m", f"must be one [x, y, z] per sample, got {n}"))
        else:
            for i, row in enumerate(tcp):
                why = _numbers(row, 3, MAX_COORD_M)
                if why is not None:
                    out.append((f"joint_trajectory.tcp_m[{i}]", why))
                    break
    for where, names in (("joint_trajectory.joint_names", jt.get("joint_names")),
                         ("joint_names", run.get("joint_names"))):  # fmt: skip
        if names is None:
            continue
        if not isinstance(names, list) or not all(
            isinstance(x, str) and 0 < len(x) <= 64 for x in names
        ):
            out.append((where, "must be a list of names (strings of 1 to 64 characters)"))
        elif n_joints is not None and len(names) != n_joints:
            out.append((where, f"has {len(names)} names for {n_joints} joints"))
    return out


def from_run(run: dict, source: str = "<run>") -> Joints:
    """The joint trajectory of one `esaco plan --json` run; a clear error where it has none
    (one line per problem)."""
    where = f"{source}: seed {run.get('seed', '?')}"
    if "success" not in run:
        raise ExportError(f"{where}: not a plan (no `success` key)")
    problems = check_run(run)
    if problems:
        raise ExportError("\n".join(f"{where}: {k}: {m}" for k, m in problems[:50]))
    if not run["success"]:
        raise ExportError(
            f"{where}: the plan failed ({run.get('message', 'no path')}); nothing to export"
        )
    jt = run.get("joint_trajectory")
    if jt is None:
        raise ExportError(
            f"{where}: the plan has a gripper path only (no arm, no joint_trajectory); "
            "plan with an arm to export joint motion"
        )
    t = np.asarray(jt["t_s"], dtype=np.float64)
    q = np.radians(np.asarray(jt["q_deg"], dtype=np.float64))
    names = jt.get("joint_names") or run.get("joint_names")  # a URDF arm's plan names its joints
    names = tuple(names or (f"joint{i + 1}" for i in range(q.shape[1])))
    tcp = jt.get("tcp_m")
    return _check(
        Joints(t, q, names, run.get("arm"), None if tcp is None else np.asarray(tcp, float)),
        where,
    )


# ---------------------------------------------------------------------------------------------
# CSV and ROS JointTrajectory


def velocities(t: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Joint speeds and accelerations at the samples, by second-order finite differences
    (numpy.gradient on the uneven times), zero at both ends (the trajectory starts and ends at
    rest)."""
    qd = np.gradient(q, t, axis=0, edge_order=2)
    qdd = np.gradient(qd, t, axis=0, edge_order=2)
    qd[0] = qd[-1] = 0.0
    return qd, qdd


def to_csv(traj) -> str:
    j = _check(_as_joints(traj), "trajectory")
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["t_s", *(f"{n}_rad" for n in j.joint_names)])
    for t, row in zip(j.t, j.q):
        w.writerow([repr(float(t)), *(repr(float(v)) for v in row)])
    return out.getvalue()


def _duration(t: float) -> dict:
    ns = int(round(t * 1e9))
    return {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}


def to_ros(traj, frame_id: str = "base_link") -> dict:
    """A `trajectory_msgs/msg/JointTrajectory` as a plain dict (ROS 2 field names)."""
    j = _check(_as_joints(traj), "trajectory")
    qd, qdd = velocities(j.t, j.q)
    t0 = j.t[0]
    return {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame_id},
        "joint_names": list(j.joint_names),
        "points": [
            {
                "positions": [float(v) for v in j.q[k]],
                "velocities": [float(v) for v in qd[k]],
                "accelerations": [float(v) for v in qdd[k]],
                "effort": [],
                "time_from_start": _duration(float(j.t[k] - t0)),
            }
            for k in range(len(j.t))
        ],
    }


# ---------------------------------------------------------------------------------------------
# ABB RAPID


def irb120_axes_deg(q_rad: np.ndarray) -> np.ndarray:
    """The paper arm's joint angles (rad) as IRB 120 axis angles (deg, ABB's convention)."""
    return np.asarray(IRB120_SIGN) * (np.degrees(q_rad) - np.asarray(IRB120_ZERO_DEG))


def keep_samples(t: np.ndarray, q: np.ndarray, tol: float) -> np.ndarray:
    """Indices of the samples kept as targets: the first, the last, and between them few enough
    that every sample stays within `tol` (each joint) of the straight joint-space line between
    the kept samples around it, as the controller moves between targets.

    Greedy, forward: from the last kept sample i, the move is stretched to the farthest j found
    by galloping (j = i + 1, 2, 4, 8, ... while the chord i -> j keeps every skipped sample
    within tol), then by bisection between the last good and the first bad j. Each chord tested
    costs its length, a move of L samples takes O(log L) tests, so the whole pass is
    O(n log n) (it was O(n^2): 7 s for 20,000 samples). The deviation is checked, never
    assumed: every chord kept has had all of its skipped samples measured; a chord is not
    monotone in j in general, so the bisection may stop short of the longest chord, which only
    keeps a target more. Written here: it is a few lines, and no library thins to a per-joint
    bound on a timed path."""
    t = np.asarray(t, float)
    q = np.asarray(q, float)
    n = len(t)

    def fits(i: int, j: int) -> bool:
        if j <= i + 1:
            return True
        s = (t[i + 1 : j] - t[i]) / (t[j] - t[i])
        chord = q[i] + s[:, None] * (q[j] - q[i])
        return bool(np.max(np.abs(chord - q[i + 1 : j])) <= tol)

    keep = [0]
    i = 0
    while i < n - 1:
        good, step = i + 1, 1
        bad = None
        while True:
            j = min(i + 2 * step, n - 1)
            if j <= good:
                break
            if fits(i, j):
                good = j
                if j == n - 1:
                    break
                step *= 2
            else:
                bad = j
                break
        if bad is not None:
            while bad - good > 1:
                mid = (good + bad) // 2
                if fits(i, mid):
                    good = mid
                else:
                    bad = mid
        keep.append(good)
        i = good
    return np.array(keep)


def _rapid_num(v: float, digits: int = 4) -> str:
    s = f"{v:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def to_rapid(
    traj,
    module: str = "EsacoPlan",
    tool_length_mm: float = 100.0,
    payload_kg: float = 0.5,
    comment: str = "",
    tol_deg: float = RAPID_TOL_DEG,
) -> str:
    """An ABB RAPID module: `PROC main()` moves through the kept samples with `MoveAbsJ`, each
    move lasting exactly its share of the timed trajectory (`\\T`), zone `z1` between targets and
    `fine` at the ends. The tool is the paper's gripper (`tool_length_mm` along the flange's z).
    """
    j = _check(_as_joints(traj), "trajectory")
    if j.q.shape[1] != 6:
        raise ExportError(f"RAPID export needs a 6-axis arm; this trajectory has {j.q.shape[1]}")
    if j.arm is not None and j.arm not in RAPID_ARMS:
        raise ExportError(
            f"RAPID export maps the paper arm's joints to the IRB 120's axes; this plan's arm is "
            f"{j.arm!r} (export .csv or .json instead)"
        )
    if not module.isidentifier() or len(module) > 32:
        raise ExportError(
            f"RAPID module name {module!r} must be an identifier of 32 characters at most"
        )
    axes = irb120_axes_deg(j.q)
    for k, (lo, hi) in enumerate(IRB120_RANGE_DEG):
        bad = (axes[:, k] < lo - 1e-6) | (axes[:, k] > hi + 1e-6)
        if bad.any():
            i = int(np.argmax(bad))
            raise ExportError(
                f"axis {k + 1} would be {axes[i, k]:.2f} deg at t = {j.t[i]:.3f} s, outside the "
                f"IRB 120's range [{lo}, {hi}] deg"
            )
    keep = keep_samples(j.t, np.degrees(j.q), tol_deg)
    # No move of zero written time (\T:=0): the times are written to 1 us and _check asks
    # MIN_STEP_S = 10 us between samples, so every kept move lasts at least that.
    t_written = np.round(j.t - j.t[0], 6)
    if np.any(np.diff(t_written[keep]) <= 0):
        raise ExportError("a move between two targets would last no time as written (1 us)")
    tcp = None
    if j.tcp is not None:
        tcp = np.asarray(j.tcp, float) * 1000.0
    else:
        from core.arm.preset import load_preset

        arm = load_preset(j.arm or RAPID_ARMS[0])  # the plan's own arm (one RAPID maps)
        tcp = arm.fk(j.q)[:, :3, 3] * 1000.0
    lines = [
        f"MODULE {module}",
        "    ! Written by `esaco export`: the joint motion of one ESACO plan for an ABB IRB 120.",
        "    ! Axis angles in degrees (ABB convention), converted from the paper's D-H angles by",
        "    ! axis_i = sign_i * (q_i - zero_i), zero = "
        + _rapid_list(IRB120_ZERO_DEG)
        + ", sign = "
        + _rapid_list(IRB120_SIGN)
        + ".",
        "    ! Each MoveAbsJ lasts the time \\T of that move in the timed trajectory; its speeddata",
        "    ! is the TCP speed of the move (mm/s). The TCP positions (mm, base frame) of the",
        "    ! paper's arm model follow each target as comments.",
        f"    ! Targets thinned from {len(j.t)} samples to {len(keep)}: every sample lies within "
        f"{_rapid_num(tol_deg)} deg",
        "    ! (each axis) of the straight joint-space line between the targets around it.",
    ]
    for c in comment.splitlines():
        lines.append(f"    ! {c}")
    lines.append(
        "    PERS tooldata esacoGripper := [TRUE, [[0, 0, "
        f"{_rapid_num(tool_length_mm)}], [1, 0, 0, 0]], [{_rapid_num(payload_kg)}, [0, 0, "
        f"{_rapid_num(tool_length_mm / 2)}], [1, 0, 0, 0], 0, 0, 0]];"
    )
    ext = "[9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]"
    for n, k in enumerate(keep):
        lines.append(
            f"    CONST jointtarget jt{n} := [{_rapid_list(axes[k])}, {ext}];"
            f"  ! t = {_rapid_num(j.t[k], 6)} s, TCP {_rapid_list(tcp[k], 2)}"
        )
    speeds = []
    # Each move's time is the difference of the rounded times of its ends, so the times summed
    # along main() give back every target's time to the written precision.
    for a, b in zip(keep[:-1], keep[1:]):
        dt = float(t_written[b] - t_written[a])
        dist = float(np.sum(np.linalg.norm(np.diff(tcp[a : b + 1], axis=0), axis=1)))
        v = max(dist / float(j.t[b] - j.t[a]), 1.0)
        if not (math.isfinite(v) and dt > 0):
            raise ExportError(f"the move to target {len(speeds) + 1} has no finite speed")
        speeds.append((dt, v))
    for n, (_, v) in enumerate(speeds, 1):
        lines.append(f"    CONST speeddata sp{n} := [{_rapid_num(v, 3)}, 500, 5000, 1000];")
    lines += [
        "",
        "    PROC main()",
        "        MoveAbsJ jt0, v100, fine, esacoGripper;",
    ]
    for n, (dt, _) in enumerate(speeds, 1):
        zone = "fine" if n == len(speeds) else "z1"
        lines.append(
            f"        MoveAbsJ jt{n}, sp{n}\\T:={_rapid_num(dt, 6)}, {zone}, esacoGripper;"
        )
    lines += ["    ENDPROC", "ENDMODULE", ""]
    return "\n".join(lines)


def _rapid_list(v, digits: int = 4) -> str:
    return "[" + ", ".join(_rapid_num(float(x), digits) for x in v) + "]"


# ---------------------------------------------------------------------------------------------


def render(traj, suffix: str, **rapid) -> str:
    """The text of the export for a file suffix (.mod, .csv, .json)."""
    suffix = suffix.lower()
    if suffix == ".mod":
        return to_rapid(traj, **rapid)
    if suffix == ".csv":
        return to_csv(traj)
    if suffix == ".json":
        return json.dumps(to_ros(traj), indent=1) + "\n"
    raise ExportError(
        f"unknown export format {suffix or '(no extension)'!r}; known: {', '.join(FORMATS)}"
    )


def write(traj, path: str | os.PathLike, **rapid) -> Path:
    """Write the export chosen by the file's suffix, atomically: a temporary file in the same
    folder, flushed to disk, then renamed over the target; the temporary file is removed on
    every failure (a full disk, a file size limit, an interrupt). A target that exists and is
    not a regular file (a directory, a symbolic link, a FIFO, a device) is refused, not
    replaced."""
    p = Path(path)
    text = render(traj, p.suffix, **rapid)
    if not p.parent.is_dir():
        raise ExportError(f"{p}: the folder {p.parent} does not exist")
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        st = None
    except OSError as e:
        raise ExportError(f"{p}: cannot be written: {e.strerror}") from None
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = (
            "a symbolic link" if stat.S_ISLNK(st.st_mode)
            else "a directory" if stat.S_ISDIR(st.st_mode)
            else "a FIFO" if stat.S_ISFIFO(st.st_mode)
            else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)
            else "not a regular file"
        )  # fmt: skip
        raise ExportError(f"{p}: is {kind}; an export replaces only a regular file")
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an export is an ordinary file
        os.replace(tmp, p)
        tmp = None
    except OSError as e:
        raise ExportError(f"{p}: cannot be written: {e.strerror or e}") from None
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return p


def rapid_module_name(path: str | os.PathLike) -> str:
    """A RAPID identifier from a file name (letters, digits, underscores; a letter first)."""
    stem = "".join(c if c.isalnum() else "_" for c in Path(path).stem)
    if not stem or not stem[0].isalpha():
        stem = "M" + stem
    return stem[:32]
