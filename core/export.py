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

import csv
import io
import json
import os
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
    if np.any(np.diff(j.t) <= 0):
        raise ExportError(f"{source}: the trajectory's times must increase strictly")
    return j


def read_runs(path: str | os.PathLike) -> list[dict]:
    """The runs in a file written by `esaco plan --json` (one object a line), or a JSON object
    or array of objects."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ExportError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ExportError(f"{p}: cannot be read: {e}") from None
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
    if not runs or not all(isinstance(r, dict) for r in runs):
        raise ExportError(f"{p}: holds no plan (expected the output of `esaco plan --json`)")
    return runs


def from_run(run: dict, source: str = "<run>") -> Joints:
    """The joint trajectory of one `esaco plan --json` run; a clear error where it has none."""
    where = f"{source}: seed {run.get('seed', '?')}"
    if "success" not in run:
        raise ExportError(f"{where}: not a plan (no `success` key)")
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
    try:
        t = np.asarray(jt["t_s"], dtype=np.float64)
        q = np.radians(np.asarray(jt["q_deg"], dtype=np.float64))
    except (KeyError, TypeError, ValueError) as e:
        raise ExportError(f"{where}: joint_trajectory needs t_s and q_deg ({e})") from None
    if q.ndim != 2:
        raise ExportError(f"{where}: joint_trajectory.q_deg must be one row of angles per sample")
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
    """Indices of the samples kept as targets: the first, the last, and as few between as keep
    every sample within `tol` (each joint) of the straight joint-space line between the kept
    samples around it, as the controller moves between targets.

    A greedy forward pass, written here because it is a few lines: extend the current move while
    the samples it skips stay within tol of its chord."""
    keep = [0]
    i, n = 0, len(t)
    while i < n - 1:
        best = i + 1
        for j in range(i + 2, n):
            s = (t[i + 1 : j] - t[i]) / (t[j] - t[i])
            chord = q[i] + s[:, None] * (q[j] - q[i])
            if np.max(np.abs(chord - q[i + 1 : j])) > tol:
                break
            best = j
        keep.append(best)
        i = best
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
    tcp = None
    if j.tcp is not None:
        tcp = np.asarray(j.tcp, float) * 1000.0
    else:
        from core.arm import kinematics
        from core.arm.preset import load_preset

        arm = load_preset("paper-6dof")
        tcp = kinematics.fk(arm, j.q)[:, :3, 3] * 1000.0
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
    t_written = np.round(j.t - j.t[0], 6)
    for a, b in zip(keep[:-1], keep[1:]):
        dt = float(t_written[b] - t_written[a])
        dist = float(np.sum(np.linalg.norm(np.diff(tcp[a : b + 1], axis=0), axis=1)))
        speeds.append((dt, max(dist / float(j.t[b] - j.t[a]), 1.0)))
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
    """Write the export chosen by the file's suffix, atomically (temporary file + rename)."""
    p = Path(path)
    text = render(traj, p.suffix, **rapid)
    if not p.parent.is_dir():
        raise ExportError(f"{p}: the folder {p.parent} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; an export is an ordinary file
        os.replace(tmp, p)
    except OSError as e:
        raise ExportError(f"{p}: cannot be written: {e.strerror or e}") from None
    return p


def rapid_module_name(path: str | os.PathLike) -> str:
    """A RAPID identifier from a file name (letters, digits, underscores; a letter first)."""
    stem = "".join(c if c.isalnum() else "_" for c in Path(path).stem)
    if not stem or not stem[0].isalpha():
        stem = "M" + stem
    return stem[:32]
