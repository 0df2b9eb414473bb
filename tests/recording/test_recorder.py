"""The recorder writes every stream where docs/recording.md says, and reads back equal to what it
was fed: tests open the real .rrd file with rerun's reader."""

from __future__ import annotations

import numpy as np
import pytest

from core.recording import JOINTS, BoardTelemetry, Recorder, RecordingError, arm_link_points
from tests.recording import readback
from tests.recording.conftest import trajectory


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, scene, planned):
    """One recording: the plan, a timed trajectory with the arm's links, board telemetry."""
    path = tmp_path_factory.mktemp("rec") / "plan.rrd"
    t, q = trajectory()
    links = arm_link_points(scene, q)
    tm = BoardTelemetry(
        commanded_t_s=t,
        commanded_deg=np.column_stack([q, np.full(len(t), 45.0)]),
        measured_t_s=np.arange(0, 2.4, 0.02),
        measured_deg=np.zeros((120, 7)),
        status_t_s=np.array([0.0, 0.5, 1.0, 1.5]),
        queue_fill=np.array([16, 12, 8, 0]),
        counters={"resends": [0, 0, 1, 1], "bad_frames": [0, 1, 1, 1]},
        events=[(0.0, "info", "ARMED"), (1.2, "warn", "STOP (byte)")],
    )
    with Recorder(path) as rec:
        run = rec.plan(planned, scene)
        rec.trajectory(run, t, q, links_cm=links)
        rec.telemetry(run, tm)
    return path, run, t, q, links, tm


def test_every_stream_has_its_entity_path(recorded):
    path, run, *_ = recorded
    assert run == "esaco-1"
    got = readback.entities(path)
    want = {
        "/cell/workspace",
        "/cell/obstacles",
        "/cell/clearance",
        "/cell/start",
        "/cell/goal",
        f"/runs/{run}/waypoints",
        f"/runs/{run}/path",
        f"/runs/{run}/convergence",
        f"/runs/{run}/arm/links",
        f"/runs/{run}/arm/joints",
        f"/runs/{run}/board/queue_fill",
        f"/runs/{run}/board/link/resends",
        f"/runs/{run}/board/link/bad_frames",
        f"/runs/{run}/board/events",
    }
    want |= {f"/runs/{run}/joints/{q}" for q in JOINTS}
    want |= {f"/runs/{run}/board/commanded/{q}" for q in (*JOINTS, "gripper")}
    want |= {f"/runs/{run}/board/measured/{q}" for q in (*JOINTS, "gripper")}
    assert want <= got, sorted(want - got)


def test_each_joint_series_has_one_row_per_trajectory_sample_at_its_time(recorded):
    path, run, t, q, *_ = recorded
    for j, name in enumerate(JOINTS):
        times, values = readback.scalars(path, f"/runs/{run}/joints/{name}", "time")
        assert len(values) == len(t) == 37
        np.testing.assert_allclose(times, t, atol=1e-9)  # nanosecond durations
        np.testing.assert_array_equal(values, q[:, j])  # float64 scalars, exact


def test_logged_paths_equal_the_plans_path_cm_to_float32(recorded, planned):
    """Rerun stores 3D points as float32: the logged points are the plan's points in cm, rounded
    to float32, exactly; and within 1e-5 cm of the JSON's path_cm."""
    path, run, *_ = recorded
    js = planned.to_json()
    for entity, key, metres in (
        ("path", "path_cm", planned.path),
        ("waypoints", "waypoints_cm", planned.waypoints),
    ):
        _, strips = readback.rows(path, f"/runs/{run}/{entity}", "LineStrips3D:strips")
        assert len(strips) == 1 and len(strips[0]) == 1  # one row, one strip
        pts = np.asarray(strips[0][0], dtype=np.float32)
        assert pts.shape == (len(metres), 3)
        np.testing.assert_array_equal(pts, (metres * 100).astype(np.float32))
        np.testing.assert_allclose(pts, np.asarray(js[key]), rtol=0, atol=1e-5)


def test_convergence_is_one_row_per_iteration_on_the_iteration_timeline(recorded, planned):
    path, run, *_ = recorded
    it, values = readback.scalars(path, f"/runs/{run}/convergence", "iteration")
    conv = planned.convergence * 100
    ok = np.isfinite(conv)
    np.testing.assert_array_equal(it, np.arange(1, len(conv) + 1)[ok])
    np.testing.assert_array_equal(values, conv[ok])
    assert np.all(np.diff(values) <= 0)  # the best length so far never grows


def test_obstacles_are_named_boxes_at_their_bounds(recorded, scene):
    path, *_ = recorded
    _, labels = readback.rows(path, "/cell/obstacles", "Boxes3D:labels")
    _, centers = readback.rows(path, "/cell/obstacles", "Boxes3D:centers")
    _, half = readback.rows(path, "/cell/obstacles", "Boxes3D:half_sizes")
    assert labels[0] == [b.name for b in scene.obstacles] == ["B1", "B2", "B3"]
    c, h = np.asarray(centers[0]), np.asarray(half[0])
    np.testing.assert_allclose(c - h, [np.asarray(b.min) * 100 for b in scene.obstacles], atol=1e-4)
    np.testing.assert_allclose(c + h, [np.asarray(b.max) * 100 for b in scene.obstacles], atol=1e-4)
    _, start = readback.rows(path, "/cell/start", "Points3D:positions")
    np.testing.assert_allclose(start[0][0], np.asarray(scene.start.position) * 100, atol=1e-5)


def test_the_arm_is_drawn_from_forward_kinematics_one_row_per_sample(recorded, scene):
    path, run, t, q, links, _ = recorded
    if links is None:
        pytest.skip("core.arm is not there")
    times, strips = readback.rows(path, f"/runs/{run}/arm/links", "LineStrips3D:strips", "time")
    assert len(strips) == len(t)
    np.testing.assert_allclose(times, t, atol=1e-9)
    first = np.asarray(strips[0][0])
    assert first.shape == (8, 3)  # base, frames 1..6, the TCP
    # the base sits at -origin_in_base in the scenario frame (cm)
    from core.arm.collision import origin_in_base

    np.testing.assert_allclose(first[0], -np.asarray(origin_in_base(scene)) * 100, atol=1e-4)
    np.testing.assert_allclose(first, links[0], atol=1e-4)


def test_board_telemetry_streams_and_events_are_on_the_time_timeline(recorded):
    path, run, t, q, links, tm = recorded
    times, values = readback.scalars(path, f"/runs/{run}/board/commanded/q3", "time")
    np.testing.assert_array_equal(values, q[:, 2])
    assert len(readback.scalars(path, f"/runs/{run}/board/measured/gripper", "time")[1]) == 120
    _, fill = readback.scalars(path, f"/runs/{run}/board/queue_fill", "time")
    np.testing.assert_array_equal(fill, [16, 12, 8, 0])
    _, bad = readback.scalars(path, f"/runs/{run}/board/link/bad_frames", "time")
    np.testing.assert_array_equal(bad, [0, 1, 1, 1])
    times, text = readback.rows(path, f"/runs/{run}/board/events", "TextLog:text", "time")
    _, level = readback.rows(path, f"/runs/{run}/board/events", "TextLog:level", "time")
    assert [x[0] for x in text] == ["ARMED", "STOP (byte)"]
    assert [x[0] for x in level] == ["INFO", "WARN"]
    assert times == [0.0, 1.2]


def test_the_blueprint_holds_a_3d_view_beside_time_series_views(recorded):
    path, run, *_ = recorded
    views = readback.blueprint_views(path)
    kinds = [v["class"] for v in views]
    assert kinds.count("3D") == 1
    assert kinds.count("TimeSeries") >= 2
    by_name = {v["name"]: v for v in views}
    joints = next(v for n, v in by_name.items() if n.startswith("joint angles"))
    conv = next(v for n, v in by_name.items() if n.startswith("convergence"))
    assert joints["contents"] == [f"+ /runs/{run}/joints/**"]
    assert conv["contents"] == [f"+ /runs/{run}/convergence"]
    assert any(v["class"] == "TextLog" for v in views)
    assert views[0]["timeline"] == "time"


def test_a_plans_joint_trajectory_is_recorded_with_the_arm_drawn_by_fk(tmp_path, scene, planned):
    """`Recorder.plan` takes the arm stage's `ArmTrajectory` (t s, q rad; the typed value, not
    the JSON) and records its joints in degrees and the arm's links, one row per sample."""
    from dataclasses import replace

    from core.interfaces import ArmTrajectory

    t, q = trajectory(n=23)
    result = replace(planned, trajectory=ArmTrajectory(t, np.radians(q)))
    path = tmp_path / "arm.rrd"
    with Recorder(path) as rec:
        run = rec.plan(result, scene)
    for j, name in enumerate(JOINTS):
        times, values = readback.scalars(path, f"/runs/{run}/joints/{name}", "time")
        np.testing.assert_allclose(times, t, atol=1e-9)
        np.testing.assert_allclose(values, q[:, j], rtol=1e-12, atol=1e-12)  # deg -> rad -> deg
    if arm_link_points(scene, q) is not None:
        _, strips = readback.rows(path, f"/runs/{run}/arm/links", "LineStrips3D:strips", "time")
        assert len(strips) == 23
    assert readback.blueprint_views(path)[0]["timeline"] == "time"


def test_runs_with_the_same_seed_get_their_own_entity_paths(tmp_path, scene, planned):
    path = tmp_path / "two.rrd"
    with Recorder(path) as rec:
        a = rec.plan(planned, scene)
        b = rec.plan(planned, scene)
    assert (a, b) == ("esaco-1", "esaco-1-2")
    got = readback.entities(path)
    assert {"/runs/esaco-1/path", "/runs/esaco-1-2/path"} <= got


def test_a_plan_without_trajectory_opens_on_the_iteration_timeline(tmp_path, scene, planned):
    path = tmp_path / "plan.rrd"
    with Recorder(path) as rec:
        rec.plan(planned, scene)
    views = readback.blueprint_views(path)
    assert views[0]["timeline"] == "iteration"
    assert not any(e.startswith("/runs/esaco-1/joints") for e in readback.entities(path))


def test_an_exception_mid_run_still_leaves_a_complete_file(tmp_path, scene, planned):
    path = tmp_path / "boom.rrd"
    t, q = trajectory()
    with pytest.raises(RuntimeError, match="planner blew up"):
        with Recorder(path) as rec:
            run = rec.plan(planned, scene)
            rec.trajectory(run, t, q)
            raise RuntimeError("planner blew up")
    got = readback.entities(path)  # through .store(): the footer was written
    assert f"/runs/{run}/path" in got and f"/runs/{run}/joints/q6" in got


@pytest.mark.parametrize(
    "name, message",
    [
        ("missing/out.rrd", "folder {d}/missing does not exist"),
        ("out.txt", "a recording file must end in .rrd"),
        ("adir.rrd", "is a folder, not a file"),
    ],
)
def test_a_file_that_cannot_be_written_is_one_line_error(tmp_path, name, message):
    (tmp_path / "adir.rrd").mkdir()
    with pytest.raises(RecordingError) as e:
        Recorder(tmp_path / name)
    text = str(e.value)
    assert message.format(d=tmp_path) in text and "\n" not in text


def test_a_trajectory_of_the_wrong_shape_is_one_line_error(tmp_path):
    with Recorder(tmp_path / "x.rrd") as rec:
        with pytest.raises(RecordingError, match=r"q_deg \(N, 6\)"):
            rec.trajectory("r", np.arange(3.0), np.zeros((3, 5)))
        with pytest.raises(RecordingError, match=r"arm links"):
            rec.trajectory("r", np.arange(3.0), np.zeros((3, 6)), links_cm=np.zeros((2, 8, 3)))
