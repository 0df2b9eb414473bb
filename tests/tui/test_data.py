"""The app's plain-data layer (esaco_tui/data): no Textual, so plain fast tests."""

from __future__ import annotations

import statistics

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import planners
from core import scenario as sc
from esaco_tui.data import document, projection, results, runs
from hil.board import check_limits, to_ddeg
from tests.tui.conftest import PAPER


@pytest.fixture(scope="module")
def paper():
    return sc.load(PAPER)


@pytest.fixture(scope="module")
def esaco_result(paper):
    return planners.plan(paper, "esaco", 1)


def test_document_reports_what_core_reports_for_a_typed_value(paper_copy):
    doc = document.ScenarioDocument.open(paper_copy)
    doc.set_text("planner.rho", "1.5")
    doc.set_text("goal.position", "21, 8")
    chk = doc.check()
    raw = sc.to_dict(sc.load(paper_copy))
    raw["planner"]["rho"] = 1.5
    raw["goal"]["position"] = "21, 8"
    with pytest.raises(sc.ScenarioError) as e:
        sc.parse(raw, paper_copy)
    assert list(chk.issues) == e.value.issues
    assert chk.for_field("planner.rho") == ["planner.rho: must be < 1, got 1.5"]
    assert chk.for_field("goal.position")[0].startswith("goal.position: must be three numbers")
    assert not chk.ok and doc.dirty


def test_document_opens_center_size_boxes_as_min_max(tmp_path):
    text = PAPER.read_text().replace(
        "min = [3, 8, 0]\nmax = [7, 12, 8]", "center = [5, 10, 4]\nsize = [4, 4, 8]"
    )
    f = tmp_path / "cs.toml"
    f.write_text(text)
    doc = document.ScenarioDocument.open(f)
    assert doc.obstacle_texts(0) == ("B1", "3, 8, 0", "7, 12, 8")
    assert doc.check().ok


def test_a_file_with_problems_opens_for_fixing_and_a_non_toml_file_does_not(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(PAPER.read_text().replace("resolution = 1.0", "resolution = -1"))
    doc = document.ScenarioDocument.open(bad)
    assert doc.check().for_field("workspace.resolution")
    junk = tmp_path / "junk.toml"
    junk.write_text("this is = = not toml")
    with pytest.raises(sc.ScenarioError) as e:
        document.ScenarioDocument.open(junk)
    assert e.value.issues[0].key == "(syntax)"


def test_projection_puts_boxes_start_goal_and_path_where_they_are(paper, esaco_result):
    scene = projection.Scene.of(paper, esaco_result.path)
    cells = projection.project(scene, "xy", 25, 25)  # one cell per centimetre
    # B1 spans x 3..7, y 8..12: cell (col 4, row 24-10) is inside it
    assert cells[24 - 10][4].style in (projection.OBSTACLE, projection.LABEL, projection.PATH)
    assert cells[24 - 20][22].style == projection.EMPTY
    # a point on a cell boundary falls in the cell below it: row = floor((25 - y) / 1)
    assert cells[25 - 10][1].char == "S" and cells[25 - 8][21].char == "G"
    n_path = sum(c.style == projection.PATH for row in cells for c in row)
    assert n_path >= 15
    side = projection.to_text(projection.project(scene, "xz", 25, 25))
    assert "B3" in side and side.count("S") == 1


def test_table5_summary_matches_the_statistics(esaco_result, paper):
    rows = [results.row_of(planners.plan(paper, "aco", s)) for s in (1, 2, 3)]
    rows.append(results.row_of(esaco_result))
    summary = {s.planner: s for s in results.summarise(rows)}
    lengths = [r.length_cm for r in rows[:3]]
    aco = summary["aco"]
    assert aco.runs == 3 and aco.successes == 3
    assert aco.min_length_cm == min(lengths)
    assert aco.mean_length_cm == pytest.approx(statistics.fmean(lengths))
    assert aco.std_length_cm == pytest.approx(statistics.stdev(lengths))
    assert summary["esaco"].std_length_cm == 0.0
    cells = results.table5_cells(aco)
    assert cells[2] == "3/3" and len(cells) == len(results.TABLE5_COLUMNS)


def test_a_failed_or_point_only_run_has_no_motion_and_is_refused_in_one_line(paper):
    from dataclasses import replace

    failed = planners.failure("astar", 3, "no path: walled in", 0.0)
    assert runs.refusal(runs.Run(failed, paper, None)) == (
        "not sent: astar seed 3 did not succeed (no path: walled in)"
    )
    point_only = replace(paper, arm=sc.ArmConfig(preset="none"))
    run = runs.plan_run(point_only, "esaco", 1)
    assert run.result.success and run.motion is None and run.result.trajectory is None
    why = runs.refusal(run)
    assert why.startswith("not sent: esaco seed 1 has no arm trajectory") and "\n" not in why


def test_the_motion_sent_is_the_verified_one_in_the_boards_units_from_its_home(paper):
    run = runs.plan_run(paper, "esaco", 1)
    assert runs.refusal(run) is None
    t, q = runs.samples_deg(run.motion)
    assert t[0] == 0 and np.all(np.diff(t) > 0) and q.shape == (len(run.motion.trajectory), 6)
    assert np.allclose(np.radians(q), run.motion.trajectory.q)
    assert np.allclose(np.radians(q[0]), run.motion.home)  # it starts where Arm puts the arm
    ms = np.round(t * 1000).astype(int)
    q7 = np.array([to_ddeg(list(r) + [45.0]) for r in q[1:]])
    check_limits(q7, np.diff(ms), np.array(to_ddeg(list(q[0]) + [45.0])))
    assert "verified motion" in runs.describe(run)


def test_table5_never_pools_runs_of_different_cells(esaco_result):
    a = results.row_of(esaco_result, cell="paper [1]")
    b = results.row_of(esaco_result, cell="walled [2]")
    summary = results.summarise([a, b, a])
    assert [(s.cell, s.planner, s.runs) for s in summary] == [
        ("paper [1]", "esaco", 2),
        ("walled [2]", "esaco", 1),
    ]
    cells = results.table4_cells(results.row_of(esaco_result, "walled [2]", stale=True))
    assert (cells[0], cells[-1]) == ("STALE", "walled [2]")


def test_a_cells_digest_follows_what_verification_reads_and_nothing_else(paper):
    from dataclasses import replace

    here = runs.cell_of(paper)
    assert runs.cell_of(replace(paper, name="renamed")).digest == here.digest
    assert runs.cell_of(paper.with_planner(seed=7)).digest == here.digest
    wall = sc.Box("wall", (0.10, 0.0, 0.0), (0.11, 0.25, 0.25))
    changed = [
        replace(paper, obstacles=paper.obstacles + (wall,)),
        replace(paper, workspace=replace(paper.workspace, clearance=paper.workspace.clearance * 2)),
        replace(paper, part=sc.Part(0.02, 0.3)),
    ]
    for other in changed:
        assert runs.cell_of(other).digest != here.digest
    run = runs.Run(planners.failure("esaco", 1, "x", 0.0), paper, None, cell=here)
    assert runs.is_stale(run, runs.cell_of(changed[0])) and not runs.is_stale(run, here)


def test_table4_shows_the_arm_columns_only_when_the_arm_model_gave_them(esaco_result):
    from dataclasses import replace

    hit = replace(esaco_result, extra={"arm_collision_free": False, "min_clearance_cm": -0.25})
    cells = results.table4_cells(results.row_of(hit))
    assert cells[8:] == ("HIT", "-0.25", "") and len(cells) == len(results.TABLE4_COLUMNS)
    bare = results.table4_cells(results.row_of(replace(esaco_result, extra={})))
    assert bare[6:] == ("0", "yes", "-", "-", "")


def test_projection_draws_a_mesh_obstacle_in_the_cells_it_covers_hole_included():
    """The STL ring of scenarios/mesh-fixture.toml (axis along y): seen along y (XZ) its annulus
    is drawn and its hole is not; seen from the top (XY) it is a band as deep as the ring."""
    s = sc.load(PAPER.parent / "mesh-fixture.toml")
    ring = projection.Scene.of(s).meshes[0]
    name, verts, faces = ring
    assert name == "ring" and len(faces) > 0
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    centre = (lo + hi) / 2
    r_in = np.min(np.hypot(verts[:, 0] - centre[0], verts[:, 2] - centre[2]))
    r_out = np.max(np.hypot(verts[:, 0] - centre[0], verts[:, 2] - centre[2]))
    assert r_in > 0.3 * r_out  # a real hole, or the test proves nothing
    ws = s.workspace
    corner = ws.min  # start and goal out of the way of the cells looked at
    scene = projection.Scene(ws.min, ws.max, (), corner, corner, None, (ring,))
    w, h = 100, 80

    def cell(view, p):
        a, b = projection.VIEWS[view]
        c = int((p[a] - ws.min[a]) / (ws.max[a] - ws.min[a]) * w)
        r = int((ws.max[b] - p[b]) / (ws.max[b] - ws.min[b]) * h)
        return projection.project(scene, view, w, h)[r][c]

    mid = (r_in + r_out) / 2
    assert cell("xz", centre).style == projection.EMPTY  # the hole
    for dx, dz in ((mid, 0), (-mid, 0), (0, mid), (0, -mid)):
        assert cell("xz", centre + np.array([dx, 0, dz])).style in (
            projection.OBSTACLE,
            projection.LABEL,
        )
    assert cell("xz", centre + np.array([1.2 * r_out, 0, 0])).style == projection.EMPTY
    assert cell("xy", centre).style in (projection.OBSTACLE, projection.LABEL)  # the band
    assert cell("xy", centre + np.array([0, (hi[1] - lo[1]) + 0.02, 0])).style == (projection.EMPTY)
    # a moved mesh draws another picture
    moved = (name, verts + np.array([0.02, 0, 0]), faces)
    assert projection.Scene(ws.min, ws.max, (), corner, corner, None, (moved,)).key() != scene.key()


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    box=st.integers(0, 2),
    axis=st.integers(0, 2),
    corner=st.sampled_from(["min", "max"]),
    step_mm=st.integers(1, 20),
    name=st.text(min_size=1, max_size=12),
    seed=st.integers(1, 10_000),
)
def test_a_cells_digest_changes_with_any_obstacle_coordinate_and_never_with_name_or_planner(
    paper, box, axis, corner, step_mm, name, seed
):
    """Property: moving any face of any box by any amount (1..20 mm) gives another cell; a new
    name or planner seed never does."""
    from dataclasses import replace

    here = runs.cell_of(paper).digest
    b = paper.obstacles[box]
    lo, hi = list(b.min), list(b.max)
    side = lo if corner == "min" else hi
    side[axis] += step_mm / 1000 * (-1 if corner == "min" else 1)  # the box only grows
    moved = replace(b, min=tuple(lo), max=tuple(hi))
    obstacles = paper.obstacles[:box] + (moved,) + paper.obstacles[box + 1 :]
    assert runs.cell_of(replace(paper, obstacles=obstacles)).digest != here
    assert runs.cell_of(replace(paper, name=name).with_planner(seed=seed)).digest == here
