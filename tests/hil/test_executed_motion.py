"""Verify what was executed (the conformance test of the plan-to-motion pipeline).

The paper scenes' verified Motions are streamed to the board (the real firmware in simavr; a real
board with --hil-port). On the emulator the servo pulses the firmware produced are turned back
into joint angles with the actuator profile that timed the motion (firmware/limits.csv), run
through forward kinematics and the whole-arm python-fcl check against the scene: the executed
motion is collision-free, its least clearance is within the stated tolerance of the verified one
(core.arm.executed: half a timer tick per joint through the arm's reach, plus the corner a chord
between two servo frames may cut), and every part lasts what was verified, the path part what
the plan reports as `duration_s`, within one servo frame (20 ms). On a real board the same check
runs on the angles its STATUS reports, timed by the host.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from core import pipeline
from core import scenario as sc
from core.arm import actuators
from core.arm.executed import angles_from_pulses, check_executed
from hil import measure
from hil.board import motion_samples, stream_motion
from hil.sim import F_CPU_HZ

pytestmark = pytest.mark.hil

REPO = Path(__file__).resolve().parents[2]
SCENES = ("paper-3-obstacles", "paper-scenario-1", "paper-scenario-2")
FRAME_S = measure.FRAME_CYCLES / F_CPU_HZ
GRIP = 45.0


def execute(rig, board, scenario, motion):
    """Stream the motion part by part and check what was executed (sim: pulses; board: STATUS)."""
    _, q_deg = motion_samples(motion)
    board.arm(q_deg[0], GRIP)
    if rig.is_sim:
        since = rig.cycle()
        starts: list[int] = []  # emulated cycle at which each part was handed to the board
        stream_motion(board, motion, GRIP, on_part=lambda _: starts.append(rig.cycle()))
        frames = measure.servo_frames(rig.uno, since=since)
        q = angles_from_pulses(actuators.load_profile(motion.profile), frames.width_us)
        t = (frames.start - frames.start[0]) / F_CPU_HZ
        at = [(c - frames.start[0]) / F_CPU_HZ for c in starts]
        return check_executed(scenario, motion, t, q, FRAME_S, starts=at)
    telemetry: list = []
    starts_h: list[float] = []
    stream_motion(
        board,
        motion,
        GRIP,
        telemetry=telemetry,
        on_part=lambda _: starts_h.append(time.monotonic()),
    )
    t0 = telemetry[0][0]
    t = np.array([a for a, _ in telemetry]) - t0
    q = np.radians(np.array([b for _, b in telemetry]))
    period = float(np.max(np.diff(t)))  # the host's polling is the resolution here
    return check_executed(scenario, motion, t, q, period, starts=[h - t0 for h in starts_h])


@pytest.mark.parametrize("scene", SCENES)
def test_the_executed_motion_of_a_paper_scene_is_collision_free_with_its_clearance_and_duration(
    rig, board, scene
):
    s = sc.load(REPO / "scenarios" / f"{scene}.toml")
    pr = pipeline.run(s, "esaco", 1)
    assert pr.motion is not None, pr.why_no_motion
    ex = execute(rig, board, s, pr.motion)
    print(f"{scene}: " + "; ".join(ex.lines()))
    assert ex.collision_free, ex.hit
    assert ex.clearance_ok, ex.lines()
    assert ex.duration_ok, ex.lines()
    done, verified = ex.duration_of("path")
    # the plan's duration_s is the duration of the path the board ran
    assert abs(done - pr.result.extra["duration_s"]) <= ex.period_s, (done, verified)


def _scene(boxes, start, goal) -> sc.Scenario:
    cm = 0.01
    return sc.Scenario(
        name="random-cell",
        workspace=sc.Workspace((0.0, 0.0, 0.0), (0.25, 0.25, 0.25), 0.01, 0.005),
        start=sc.Pose(tuple(v * cm for v in start)),
        goal=sc.Pose(tuple(v * cm for v in goal)),
        obstacles=tuple(
            sc.Box(
                f"B{i + 1}", tuple(v * cm for v in lo), tuple((a + e) * cm for a, e in zip(lo, ext))
            )
            for i, (lo, ext) in enumerate(boxes)
        ),
        planner=sc.PlannerConfig(ants=10, iterations=10),
    )


box = st.tuples(
    st.tuples(st.integers(3, 17), st.integers(3, 17), st.just(0)),
    st.tuples(st.integers(2, 5), st.integers(2, 5), st.integers(4, 12)),
)
point = st.tuples(st.integers(0, 25), st.integers(0, 25), st.integers(1, 14))


@pytest.mark.slow
@settings(
    max_examples=3,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
@given(st.lists(box, min_size=1, max_size=3), point, point)
def test_on_random_cells_every_verified_motion_is_executed_as_verified(sim_rig, boxes, a, b):
    try:
        s = _scene(boxes, a, b)
        s = sc.loads(sc.dumps(s))  # the scenario loader's own checks (ends free, inside)
    except sc.ScenarioError:
        assume(False)
    pr = pipeline.run(s, "esaco", 1)
    assume(pr.motion is not None)
    with sim_rig.connect() as board:
        ex = execute(sim_rig, board, s, pr.motion)
    assert ex.ok, ex.lines()


def test_the_check_fails_for_a_motion_executed_slower_than_verified_or_through_a_box():
    """The executed check can fail: the verified samples themselves pass; slowed by 5% they do
    not; with the shoulder dropped into the boxes they collide."""
    s = sc.load(REPO / "scenarios" / "paper-3-obstacles.toml")
    m = pipeline.run(s, "esaco", 1).motion
    assert m is not None
    t, q = np.asarray(m.trajectory.t), np.asarray(m.trajectory.q)
    # as a board would show it: rest before, between the parts and after (one sample per frame)
    ts, qs, t0 = [], [], 0.0
    for _, sl in m.parts():
        part_t = t[sl] - t[sl][0]
        grid = np.arange(0, part_t[-1] + 0.2, FRAME_S)
        ts.append(grid + t0)
        qs.append(np.column_stack([np.interp(grid, part_t, q[sl][:, j]) for j in range(6)]))
        t0 = ts[-1][-1] + FRAME_S
    T, Q = np.concatenate(ts), np.vstack(qs)
    assert check_executed(s, m, T, Q, FRAME_S).ok
    slow = check_executed(s, m, T * 1.05, Q, FRAME_S)
    assert slow.collision_free and not slow.duration_ok
    dropped = Q.copy()
    dropped[:, 1] -= np.radians(30)
    assert not check_executed(s, m, T, dropped, FRAME_S).collision_free


def test_a_board_that_knows_its_pose_gets_the_approach_from_there_and_arm_moves_nothing(sim_rig):
    # ARM ramps from a pose the board knows in a straight line nobody checked (PROTOCOL.md
    # section 6). `esaco hil stream --plan` therefore plans and verifies the approach from where
    # the board stands, arms there (no ramp), and the executed motion passes the whole check.
    from esaco_tui.cli_hil import motion_from_pose
    from hil.board import known_pose, ramps_to

    s = sc.load(REPO / "scenarios" / "paper-3-obstacles.toml")
    pr = pipeline.run(s, "esaco", 1)
    board = sim_rig.connect()
    try:
        assert known_pose(board) is None  # after boot: the pulses would start at the ARM pose
        assert motion_from_pose(board, s, pr.motion, pr.trajectory) is pr.motion
        _, q = motion_samples(pr.motion)
        stood = q[pr.motion.path][len(q[pr.motion.path]) // 2]  # stopped half-way along the path
        board.arm(stood, GRIP)
        pose = known_pose(board)
        assert pose is not None and not ramps_to(pose, stood)
        assert ramps_to(pose, q[0])  # the motion as planned would ramp from here to its start
        m = motion_from_pose(board, s, pr.motion, pr.trajectory)
        _, q2 = motion_samples(m)
        assert not ramps_to(pose, q2[0])
        assert np.allclose(m.trajectory.q[m.path], pr.motion.trajectory.q[pr.motion.path])
        ex = execute(sim_rig, board, s, m)
        assert ex.ok, ex.lines()
    finally:
        board.close()


def test_a_motion_out_and_back_counts_as_one_and_a_flicker_at_rest_as_none():
    from core.arm.executed import moves

    tol = np.full(6, 0.001)
    rest = np.zeros((10, 6))
    out = np.zeros((21, 6))
    out[:, 1] = 0.05 * np.sin(np.linspace(0, np.pi, 21))  # leaves and comes back to its pose
    q = np.vstack([rest, out, rest])
    assert len(moves(q, tol)) == 1
    flicker = rest.copy()
    flicker[4:6, 2] = 0.0015  # one tick up and back: more than tol, never 2 tol away
    assert moves(np.vstack([flicker, flicker]), tol) == []


def test_esaco_hil_stream_verifies_its_test_motion_and_the_sim_runs_it_as_verified(
    firmware_image, capsys
):
    """The synthetic test motion goes through the same verification as a plan's (here against
    the arm on its floor, no --scene) and what the emulated board executed passes the check."""
    from esaco_tui.cli import main

    rc = main(["hil", "stream", "--port", "sim", "--duration", "1.2", "--seed", "2"])
    out = capsys.readouterr().out
    assert rc == 0, out
    lines = out.splitlines()
    assert lines[0].startswith("test motion verified against the arm on its floor"), lines[0]
    assert "streamed 60 segments (1.20 s of motion)" in out  # the 20 ms frames of 1.2 s
    assert any(x.startswith("executed: ") and x.endswith("collision-free") for x in lines), out
    # The executed duration is estimated from the 20 ms pin-edge samples (`part_duration`) and
    # is promised within one sample period of the verified 1.200 s (it read 1.199 s once).
    m = re.search(
        r"^path (\d+\.\d+) s executed, 1\.200 s verified \(resolution 20 ms\)$", out, re.M
    )
    assert m, out
    assert abs(float(m.group(1)) - 1.2) <= 0.020 + 1e-9, out
