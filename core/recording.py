"""Rerun recordings of runs: the cell, the paths, the colony's convergence, the arm in motion,
its joint angles and the board's telemetry, written to an `.rrd` file with no viewer running.

The recorder is fed plain data (a `Scenario`, a `PlanResult`, joint trajectory arrays, board
telemetry arrays) and knows nothing of the planners, the arm model or the board. It is the only
module that imports `rerun`, so `import core` and a plan without `--record` never load it.

Entity tree (positions in centimetres, the scenario frame; angles in degrees; docs/recording.md):

    cell/workspace, cell/obstacles, cell/clearance      Boxes3D (static)
    cell/meshes/<name>                                  Mesh3D (static): mesh obstacles
    cell/start, cell/goal                               Points3D (static)
    runs/<algorithm>-<seed>/waypoints, .../path         LineStrips3D (static)
    runs/<run>/convergence                              Scalars on the `iteration` timeline
    runs/<run>/joints/q1 .. q6                          Scalars on the `time` timeline (s)
    runs/<run>/arm/links, .../arm/joints                LineStrips3D / Points3D on `time`
    runs/<run>/arm/<element> (a URDF arm)               Mesh3D (static) + Transform3D on `time`
    runs/<run>/board/commanded/q1.., measured/q1..      Scalars on `time`
    runs/<run>/board/queue_fill, board/link/<counter>   Scalars on `time`
    runs/<run>/board/events                             TextLog on `time`

Nothing is lost: every logical step ends with a flush, so a process killed at any point leaves
a file that reads back with everything logged before; `close()` (also from `with`, and from the
SIGINT handler that `handle_sigint=True` installs) sends the final blueprint and writes the
footer that `rerun.chunk.RrdReader(...).store()` needs.
"""

from __future__ import annotations

import math
import os
import signal
import threading
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

APPLICATION_ID = "esaco"
CM_PER_M = 100.0
JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6")
BOARD_CHANNELS = ("q1", "q2", "q3", "q4", "q5", "q6", "gripper")

# Colours (RGBA): obstacles, their clearance, the workspace, the raw and final paths, the arm.
_OBSTACLE = (200, 90, 60, 255)
_CLEARANCE = (200, 90, 60, 90)
_WORKSPACE = (140, 140, 140, 255)
_START = (60, 180, 75, 255)
_GOAL = (230, 25, 75, 255)
_RAW = (150, 150, 220, 255)
_FINAL = (30, 110, 255, 255)
_ARM = (240, 200, 40, 255)


class RecordingError(ValueError):
    """A recording that cannot be written or fed; the message is one line for the user."""


@dataclass(frozen=True)
class BoardTelemetry:
    """What a board did during one run, on one `time` axis (seconds from the start of the
    stream). Plain arrays, so the recorder needs nothing from `hil`.

    - `commanded_t_s` (N,), `commanded_deg` (N, 6 or 7): the angles sent (the trajectory's
      samples, or the board's STATUS angles);
    - `measured_t_s` (M,), `measured_deg` (M, 6 or 7): angles recovered from the measured servo
      pulse widths (the simulated Uno's pin log), NaN where a channel had no pulse;
    - `status_t_s` (K,), `queue_fill` (K,), `counters` {name: (K,)}: link and board counters
      (resends, bad frames, NAKs, ...) at each STATUS;
    - `events`: (t_s, level, text) for STOP, restart, errors and the like.
    """

    commanded_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    commanded_deg: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    measured_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    measured_deg: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    status_t_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    queue_fill: np.ndarray = field(default_factory=lambda: np.zeros(0))
    counters: Mapping[str, Sequence[float]] = field(default_factory=dict)
    events: Sequence[tuple[float, str, str]] = ()


def check_target(path: str | os.PathLike) -> Path:
    """The file a recording will go to, or a one-line `RecordingError` saying why it cannot."""
    p = Path(path)
    if p.suffix != ".rrd":
        raise RecordingError(f"{p}: a recording file must end in .rrd")
    if p.is_dir():
        raise RecordingError(f"{p}: is a folder, not a file")
    folder = p.parent if str(p.parent) else Path(".")
    if not folder.is_dir():
        raise RecordingError(f"{p}: folder {folder} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise RecordingError(f"{p}: folder {folder} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise RecordingError(f"{p}: file is not writable")
    try:  # the real test (root passes os.access everywhere, a read-only mount does not)
        with open(p, "ab"):
            pass
    except OSError as e:
        raise RecordingError(f"{p}: cannot write: {e.strerror}") from None
    return p


def run_id(algorithm: str, seed: int) -> str:
    return f"{algorithm}-{seed}"


def _cm(points) -> np.ndarray:
    a = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return a * CM_PER_M


def _column(values) -> np.ndarray:
    return np.asarray(values, dtype=np.float64).reshape(-1)


class Recorder:
    """One `.rrd` file; every run of an invocation goes into it under `runs/<name>/`.

    Use as a context manager (or call `close()`): that writes the final blueprint and the footer.
    With `handle_sigint=True` (main thread only), Ctrl-C first closes the file, then raises
    `KeyboardInterrupt` as usual.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        recording_id: str | None = None,
        name: str | None = None,
        handle_sigint: bool = False,
    ) -> None:
        self.path = check_target(path)
        self._runs: dict[str, dict[str, bool]] = {}
        self._cell: str | None = None
        self._closed = False
        self._lock = threading.RLock()
        self.rec = rr.RecordingStream(APPLICATION_ID, recording_id=recording_id)
        try:
            self.rec.set_sinks(rr.FileSink(str(self.path)), default_blueprint=self.blueprint())
        except Exception as e:  # rerun's own error, e.g. the file cannot be created
            self.rec.disconnect()
            raise RecordingError(f"{self.path}: cannot write the recording: {e}") from None
        if name:
            self.rec.send_recording_name(name)
        self.rec.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.flush()
        self._old_sigint = None
        if handle_sigint and threading.current_thread() is threading.main_thread():
            self._old_sigint = signal.signal(signal.SIGINT, self._on_sigint)

    # -- life cycle --------------------------------------------------------------------------

    def _on_sigint(self, signum, frame) -> None:
        self.close()
        raise KeyboardInterrupt

    def flush(self) -> None:
        """Push everything logged so far into the file (blocking)."""
        self.rec.flush()

    def close(self) -> None:
        """Send the final blueprint, flush, write the footer. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self.rec.send_blueprint(self.blueprint(), make_active=True, make_default=True)
                self.rec.flush()
            finally:
                self.rec.disconnect()
                main = threading.current_thread() is threading.main_thread()
                if self._old_sigint is not None and main:
                    signal.signal(signal.SIGINT, self._old_sigint)
                    self._old_sigint = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def runs(self) -> list[str]:
        return list(self._runs)

    def _run(self, name: str) -> dict[str, bool]:
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed")
        return self._runs.setdefault(name, {})

    def new_run(self, algorithm: str, seed: int) -> str:
        """A fresh run name, `<algorithm>-<seed>`, with `-2`, `-3`... if that one is taken."""
        base = run_id(algorithm, seed)
        name, k = base, 1
        while name in self._runs:
            k += 1
            name = f"{base}-{k}"
        self._run(name)
        return name

    # -- the cell ----------------------------------------------------------------------------

    def cell(self, scenario) -> None:
        """Workspace bounds, obstacle boxes (named) and their clearance, start and goal."""
        if self._cell == scenario.name:
            return
        ws = scenario.workspace
        lo, hi = _cm(ws.min)[0], _cm(ws.max)[0]
        log = self.rec.log
        log(
            "cell/workspace",
            rr.Boxes3D(
                mins=[lo],
                sizes=[hi - lo],
                labels=[scenario.name],
                colors=[_WORKSPACE],
                fill_mode=rr.components.FillMode.MajorWireframe,
                show_labels=False,
            ),
            static=True,
        )
        if scenario.obstacles:
            mins = np.array([_cm(b.min)[0] for b in scenario.obstacles])
            maxs = np.array([_cm(b.max)[0] for b in scenario.obstacles])
            log(
                "cell/obstacles",
                rr.Boxes3D(
                    mins=mins,
                    sizes=maxs - mins,
                    labels=[b.name for b in scenario.obstacles],
                    colors=[_OBSTACLE],
                    fill_mode=rr.components.FillMode.Solid,
                    show_labels=True,
                ),
                static=True,
            )
            c = ws.clearance * CM_PER_M
            log(
                "cell/clearance",
                rr.Boxes3D(
                    mins=mins - c,
                    sizes=maxs - mins + 2 * c,
                    colors=[_CLEARANCE],
                    fill_mode=rr.components.FillMode.MajorWireframe,
                ),
                static=True,
            )
        for mo in getattr(scenario, "meshes", ()):  # mesh obstacles (core.mesh), placed
            m = mo.mesh()
            log(
                f"cell/meshes/{_entity(mo.name)}",
                rr.Mesh3D(
                    vertex_positions=np.asarray(m.vertices) * CM_PER_M,
                    triangle_indices=np.asarray(m.faces),
                    albedo_factor=_OBSTACLE,
                ),
                static=True,
            )
        log(
            "cell/start",
            rr.Points3D(_cm(scenario.start.position), labels=["start"], colors=[_START], radii=0.4),
            static=True,
        )
        log(
            "cell/goal",
            rr.Points3D(_cm(scenario.goal.position), labels=["goal"], colors=[_GOAL], radii=0.4),
            static=True,
        )
        log(
            "cell/info",
            rr.TextDocument(_cell_text(scenario), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        self._cell = scenario.name
        self.flush()

    # -- one plan ----------------------------------------------------------------------------

    def plan(self, result, scenario=None, run: str | None = None) -> str:
        """One planning run: raw grid path and final path as 3D line strips, convergence on the
        `iteration` timeline, a summary, and the joint series of `extra["joint_trajectory"]` if
        the arm model gave one. Returns the run's name (its entity path under `runs/`)."""
        if scenario is not None:
            self.cell(scenario)
        run = run or self.new_run(result.algorithm, int(result.seed))
        info = self._run(run)
        root = f"runs/{run}"
        if len(result.waypoints):
            self.rec.log(
                f"{root}/waypoints",
                rr.LineStrips3D([_cm(result.waypoints)], colors=[_RAW], radii=0.08),
                static=True,
            )
        if len(result.path):
            self.rec.log(
                f"{root}/path",
                rr.LineStrips3D([_cm(result.path)], colors=[_FINAL], radii=0.15),
                static=True,
            )
        self.rec.log(
            f"{root}/summary",
            rr.TextDocument(_run_text(run, result), media_type=rr.MediaType.MARKDOWN),
            static=True,
        )
        conv = _column(result.convergence) * CM_PER_M
        it = np.arange(1, len(conv) + 1)
        ok = np.isfinite(conv)  # no best path yet: no point (a gap in the plot)
        if ok.any():
            self.rec.send_columns(
                f"{root}/convergence",
                indexes=[rr.TimeColumn("iteration", sequence=it[ok])],
                columns=rr.Scalars.columns(scalars=conv[ok]),
            )
            self.rec.log(
                f"{root}/convergence", rr.SeriesLines(names=f"{run} best length / cm"), static=True
            )
            info["convergence"] = True
        self.flush()
        traj = getattr(result, "trajectory", None)
        if traj is not None:
            self.arm_trajectory(run, traj, scenario)
        return run

    def arm_trajectory(self, run: str, traj, scenario=None, t0: float = 0.0) -> None:
        """A `core.interfaces.ArmTrajectory` (or a `Motion`'s): its joints in degrees (the
        recording's labels) on the `time` timeline from `t0`, and the arm drawn by FK."""
        q_deg = traj.q_deg()
        if scenario is not None:
            from core.arm.pipeline import arm_of

            arm = arm_of(scenario)
            if arm is not None and arm.display_meshes():  # an arm with meshes: they move
                self.urdf_trajectory(run, traj, scenario, t0)
                return
        links = arm_link_points(scenario, q_deg) if scenario is not None else None
        self.trajectory(run, traj.t + t0, q_deg, links_cm=links)

    def urdf_trajectory(self, run: str, traj, scenario, t0: float = 0.0) -> None:
        """A URDF arm (core.arm.urdf): each joint's angle (degrees, named as in the URDF) on the
        `time` timeline, and every collision mesh of the arm (the gripper's too) logged once as a
        `Mesh3D` under `runs/<run>/arm/<element>` and moved by a `Transform3D` per sample."""
        from core.arm import urdf
        from core.arm.collision import origin_in_base
        from core.arm.pipeline import arm_of

        info = self._run(run)
        arm = arm_of(scenario)
        t = _column(traj.t + t0)
        times = [rr.TimeColumn("time", duration=t)]
        q_deg = traj.q_deg()
        for j, name in enumerate(traj.joint_names):
            path = f"runs/{run}/joints/{name}"
            self.rec.send_columns(
                path, indexes=times, columns=rr.Scalars.columns(scalars=q_deg[:, j])
            )
            self.rec.log(path, rr.SeriesLines(names=f"{name} / deg"), static=True)
        info["joints"] = True
        poses = urdf.display_poses(arm, traj.q)  # (N, G, 4, 4), base frame, m
        origin = np.asarray(origin_in_base(scenario))
        for g, (name, v, f) in enumerate(urdf.display_meshes(arm)):
            path = f"runs/{run}/arm/{_entity(name)}"
            self.rec.log(
                path,
                rr.Mesh3D(vertex_positions=v * CM_PER_M, triangle_indices=f, albedo_factor=_ARM),
                static=True,
            )
            self.rec.send_columns(
                path,
                indexes=times,
                columns=rr.Transform3D.columns(
                    translation=(poses[:, g, :3, 3] - origin) * CM_PER_M,
                    mat3x3=poses[:, g, :3, :3],
                ),
            )
        info["arm"] = True
        self.flush()

    # -- the arm in motion -------------------------------------------------------------------

    def trajectory(self, run: str, t_s, q_deg, links_cm=None) -> None:
        """Joint angles q1..q6 (degrees) as six scalar series on the `time` timeline, each sent as
        one column; with `links_cm` (N, K, 3: the arm's frame origins in the scenario frame, cm)
        the arm as a line strip and joint points per sample."""
        info = self._run(run)
        t = _column(t_s)
        q = np.asarray(q_deg, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != 6 or len(q) != len(t):
            raise RecordingError(
                f"run {run}: joint trajectory must be t_s (N,) and q_deg (N, 6), got "
                f"{t.shape} and {q.shape}"
            )
        times = [rr.TimeColumn("time", duration=t)]
        for j, name in enumerate(JOINTS):
            path = f"runs/{run}/joints/{name}"
            self.rec.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=q[:, j]))
            self.rec.log(path, rr.SeriesLines(names=f"{name} / deg"), static=True)
        info["joints"] = True
        self.flush()
        if links_cm is not None:
            pts = np.asarray(links_cm, dtype=np.float64)
            if pts.ndim != 3 or pts.shape[0] != len(t) or pts.shape[2] != 3:
                raise RecordingError(
                    f"run {run}: arm links must be (N, K, 3) with N = {len(t)}, got {pts.shape}"
                )
            n, k = pts.shape[:2]
            self.rec.send_columns(
                f"runs/{run}/arm/links",
                indexes=times,
                columns=rr.LineStrips3D.columns(strips=list(pts)).partition(np.ones(n, int)),
            )
            self.rec.send_columns(
                f"runs/{run}/arm/joints",
                indexes=times,
                columns=rr.Points3D.columns(positions=pts.reshape(-1, 3)).partition(np.full(n, k)),
            )
            self.rec.log(
                f"runs/{run}/arm/links",
                rr.LineStrips3D.from_fields(colors=[_ARM], radii=0.6),
                static=True,
            )
            self.rec.log(f"runs/{run}/arm/joints", rr.Points3D.from_fields(radii=0.9), static=True)
            info["arm"] = True
            self.flush()

    # -- the board ---------------------------------------------------------------------------

    def telemetry(self, run: str, tm: BoardTelemetry) -> None:
        """A board run: commanded and measured angles, queue fill, link counters, events."""
        info = self._run(run)
        root = f"runs/{run}/board"
        for kind, t_s, deg in (
            ("commanded", tm.commanded_t_s, tm.commanded_deg),
            ("measured", tm.measured_t_s, tm.measured_deg),
        ):
            t = _column(t_s)
            a = np.asarray(deg, dtype=np.float64)
            if not len(t):
                continue
            if a.ndim != 2 or len(a) != len(t) or a.shape[1] not in (6, 7):
                raise RecordingError(
                    f"run {run}: board {kind} angles must be (N, 6 or 7) matching t_s (N,), got "
                    f"{a.shape} and {t.shape}"
                )
            times = [rr.TimeColumn("time", duration=t)]
            for j in range(a.shape[1]):
                path = f"{root}/{kind}/{BOARD_CHANNELS[j]}"
                self.rec.send_columns(
                    path, indexes=times, columns=rr.Scalars.columns(scalars=a[:, j])
                )
                self.rec.log(
                    path, rr.SeriesLines(names=f"{kind} {BOARD_CHANNELS[j]} / deg"), static=True
                )
        t = _column(tm.status_t_s)
        if len(t):
            series = {"queue_fill": tm.queue_fill}
            series.update({f"link/{k}": v for k, v in tm.counters.items()})
            for name, values in series.items():
                v = _column(values)
                if len(v) != len(t):
                    raise RecordingError(
                        f"run {run}: board {name} has {len(v)} values for {len(t)} STATUS times"
                    )
                self.rec.send_columns(
                    f"{root}/{name}",
                    indexes=[rr.TimeColumn("time", duration=t)],
                    columns=rr.Scalars.columns(scalars=v),
                )
        info["board"] = True
        self.flush()
        for t_ev, level, text in tm.events:
            self.event(run, t_ev, text, level, flush=False)
        self.flush()

    def status(
        self, run: str, t_s: float, queue_fill: float, counters: Mapping[str, float]
    ) -> None:
        """One STATUS as it arrives (live runs); flushed at once."""
        info = self._run(run)
        self.rec.set_time("time", duration=float(t_s))
        self.rec.log(f"runs/{run}/board/queue_fill", rr.Scalars(float(queue_fill)))
        for k, v in counters.items():
            self.rec.log(f"runs/{run}/board/link/{k}", rr.Scalars(float(v)))
        self.rec.reset_time()
        info["board"] = True
        self.flush()

    def event(
        self, run: str, t_s: float, text: str, level: str = "INFO", *, flush: bool = True
    ) -> None:
        """A board or run event (STOP, restart, an error) as a text log line on `time`."""
        info = self._run(run)
        self.rec.set_time("time", duration=float(t_s))
        self.rec.log(f"runs/{run}/board/events", rr.TextLog(str(text), level=str(level).upper()))
        self.rec.reset_time()
        info["events"] = True
        if flush:
            self.flush()

    # -- the blueprint -----------------------------------------------------------------------

    def blueprint(self) -> rrb.Blueprint:
        """The 3D cell beside the joint-angle, convergence (and board) plots, for the runs so far."""
        runs = self._runs
        timed = any(i.get("joints") or i.get("board") for i in runs.values())

        # Before any run is known (the blueprint written when the file is opened, which is the
        # one a killed process leaves), the plots take every series under runs/: a plot shows
        # only the active timeline's data, so the convergence is alone on `iteration`.
        def rules(suffix: str, flag: str) -> list[str]:
            if not runs:
                return ["+ /runs/**"]
            return [f"+ /runs/{r}/{suffix}" for r, i in runs.items() if i.get(flag)]

        plots: list = [
            rrb.TimeSeriesView(
                name="joint angles / deg (time)",
                origin="/runs",
                contents=rules("joints/**", "joints") or ["- /**"],
            ),
            rrb.TimeSeriesView(
                name="convergence: best length / cm (iteration)",
                origin="/runs",
                contents=rules("convergence", "convergence") or ["- /**"],
            ),
        ]
        if any(i.get("board") for i in runs.values()):
            plots.append(
                rrb.TimeSeriesView(
                    name="board: commanded and measured / deg (time)",
                    origin="/runs",
                    contents=rules("board/commanded/**", "board")
                    + rules("board/measured/**", "board"),
                )
            )
            plots.append(
                rrb.TimeSeriesView(
                    name="board: queue fill and link counters (time)",
                    origin="/runs",
                    contents=rules("board/queue_fill", "board") + rules("board/link/**", "board"),
                )
            )
        if any(i.get("events") for i in runs.values()):
            plots.append(
                rrb.TextLogView(
                    name="board events", origin="/runs", contents=rules("board/events", "events")
                )
            )
        return rrb.Blueprint(
            rrb.Horizontal(
                rrb.Spatial3DView(
                    name="cell (cm)",
                    origin="/",
                    contents=["+ /cell/**", "+ /runs/**"],
                ),
                rrb.Vertical(*plots),
                column_shares=[3, 2],
            ),
            rrb.TimePanel(timeline="time" if timed else "iteration"),
            collapse_panels=False,
        )


# ------------------------------------------------------------------------------------------


def _entity(name: str) -> str:
    """A name as one entity path part (no slashes or spaces)."""
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name) or "_"


def arm_link_points(scenario, q_deg) -> np.ndarray | None:
    """The arm's frame origins (base, joints 1..6, TCP) in the scenario frame, cm, for each sample
    of `q_deg` (N, 6): core.arm's forward kinematics. None for `[arm] preset = "none"`."""
    from core.arm.collision import origin_in_base
    from core.arm.pipeline import arm_of

    arm = arm_of(scenario)  # the scenario's arm, found as the planner found it
    if arm is None:
        return None
    q = np.radians(np.asarray(q_deg, dtype=np.float64))
    pos_base = arm.link_points(q)  # (N, K, 3), metres, base frame
    # docs/architecture.md: the workspace frame is axis-aligned with the base, its origin at
    # origin_in_base; so a point p in the base frame is p - origin in the scenario frame.
    return (pos_base - np.asarray(origin_in_base(scenario))) * CM_PER_M


def _cell_text(s) -> str:
    ws = s.workspace
    lines = [
        f"# {s.name}",
        "",
        f"workspace {_fmt(ws.min)} .. {_fmt(ws.max)} cm, grid {ws.resolution * 100:g} cm, "
        f"clearance {ws.clearance * 100:g} cm",
        f"start {_fmt(s.start.position)} cm, goal {_fmt(s.goal.position)} cm",
        "",
        "| obstacle | min / cm | max / cm |",
        "|---|---|---|",
    ]
    lines += [f"| {b.name} | {_fmt(b.min)} | {_fmt(b.max)} |" for b in s.obstacles]
    return "\n".join(lines)


def _run_text(run: str, r) -> str:
    length = f"{r.path_length * 100:.3f} cm" if math.isfinite(r.path_length) else "-"
    return (
        f"# {run}\n\nsuccess: {'yes' if r.success else 'no'} ({r.message})\n\n"
        f"length: {length}; time: {r.runtime_s:.3f} s; best at iteration {r.iterations_to_best}; "
        f"collision free: {'yes' if r.collision_free else 'no'}"
    )


def _fmt(v: Iterable[float]) -> str:
    return "(" + ", ".join(f"{c * 100:g}" for c in v) + ")"
