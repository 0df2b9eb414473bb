"""The editor's fields come from the scenario format's declaration (core/schema.py): every key
has one, URDF arms and mesh obstacles included, and a value typed in any of them is checked by
`core.scenario.parse` and shown beside it."""

from __future__ import annotations

import copy
import shutil

from hypothesis import given, settings
from hypothesis import strategies as st
from textual.widgets import Input, Select, Static

from core import scenario as sc
from core import schema
from esaco_tui.app import EsacoApp
from esaco_tui.data.document import (
    FIELD_KEYS,
    FIELDS,
    OBSTACLE_FIELDS,
    ScenarioDocument,
    issue_target,
)
from esaco_tui.widgets.scenario_editor import fid, obid
from tests.tui.conftest import PAPER, REPO, run_async
from tests.tui.test_editor import SIZE, set_input, text_of

# Keys the editor has no input of its own for, and why: the format's name is fixed (written on
# save), and a box given by centre and size is shown (and saved) by its corners.
NOT_FIELDS = {"format", "obstacles[].center", "obstacles[].size"}


def test_the_document_has_a_field_for_every_key_of_the_declaration():
    fields = {key for key, _, _ in FIELDS}
    for k in schema.KEYS:
        if not k.editor:
            assert k.path in NOT_FIELDS, k.path
        elif k.table == "obstacles":
            assert k.name in {key for key, _, _ in OBSTACLE_FIELDS[k.variant]}, k.path
        else:
            assert k.path in fields, k.path
    assert len(fields) == len(FIELDS)  # one field a key


def test_the_editor_shows_an_input_for_every_key_of_the_declaration(paper_copy):
    async def go():
        app = EsacoApp(ScenarioDocument.open(paper_copy), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            shown = 0
            for k in schema.KEYS:
                if not k.editor:
                    continue
                wid = obid(k.variant, k.name) if k.table == "obstacles" else fid(k.path)
                widget = app.query_one("#" + wid)
                assert isinstance(widget, (Input, Select)), k.path
                shown += 1
            assert shown == len(schema.KEYS) - len(NOT_FIELDS)

    run_async(go())


def test_a_urdf_arm_and_a_mesh_obstacle_open_in_their_fields_and_are_checked_as_typed(tmp_path):
    for name in ("ur5-mesh-cell.toml",):
        shutil.copy(REPO / "scenarios" / name, tmp_path / name)
    shutil.copytree(REPO / "scenarios" / "meshes", tmp_path / "meshes")
    path = tmp_path / "ur5-mesh-cell.toml"

    async def go():
        app = EsacoApp(ScenarioDocument.open(path), record_dir="recordings")
        async with app.run_test(size=SIZE) as pilot:
            await pilot.pause()
            doc = app.document
            assert doc.check().ok
            urdf = doc.doc["arm"]["urdf"]
            assert app.query_one("#f-arm-urdf", Input).value == urdf
            assert app.query_one("#f-arm-tip-link", Input).value == doc.doc["arm"]["tip_link"]
            # the ring (a mesh): its own fields are shown, a box's are not
            variants = [doc.obstacle_variant(i) for i in range(len(doc.obstacles))]
            ring, tray = variants.index("mesh"), variants.index("box")
            editor = app.query_one("#editor")
            editor.select_obstacle(ring)
            await pilot.pause()
            assert app.query_one("#ob-mesh", Input).value == doc.obstacles[ring]["mesh"]
            assert app.query_one("#ob-mesh", Input).value.endswith("fixture.stl")
            assert app.query_one("#ob-scale", Input).value == "1.2, 1.2, 1.2"  # as saved
            assert app.query_one("#ob-mesh-row").display
            assert not app.query_one("#ob-min-row").display
            await set_input(pilot, "#ob-scale", "0")
            err = text_of(app.query_one("#ob-error", Static))
            assert f"obstacles[{ring}] (ring).scale: must be a number > 0" in err
            assert not doc.check().ok
            await set_input(pilot, "#ob-scale", "1.2")
            assert doc.check().ok
            # a box's fields come back for a box
            editor.select_obstacle(tray)
            await pilot.pause()
            assert app.query_one("#ob-min-row").display
            assert not app.query_one("#ob-mesh-row").display
            # keys the editor once had no field for
            await set_input(pilot, "#f-planner-budget-s", "-1")
            msg = text_of(app.query_one("#f-planner-budget-s-error", Static))
            assert "planner.budget_s: must be >= 0, got -1" in msg
            await set_input(pilot, "#f-planner-budget-s", "")
            assert "budget_s" not in doc.doc["planner"] and doc.check().ok
            await set_input(pilot, "#f-arm-max-tcp-speed-m-s", "1e-12")
            msg = text_of(app.query_one("#f-arm-max-tcp-speed-m-s-error", Static))
            assert "arm.max_tcp_speed_m_s: must be a number from 0.001 to 10" in msg
            await set_input(pilot, "#f-arm-max-tcp-speed-m-s", "")
            await set_input(pilot, "#f-arm-home-deg", "0, -90, 90")
            assert doc.doc["arm"]["home_deg"] == [0, -90, 90]
            await set_input(pilot, "#f-start-orientation-rpy-deg", "180, 0, 45")
            assert doc.doc["start"]["orientation_rpy_deg"] == [180, 0, 45]

    run_async(go())


PAPER_DOC = ScenarioDocument.open(PAPER).doc
TYPED = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["", " ", "1", "-1", "0", "1e309", "nan", "3.5", "1, 2", "1, 2, 3",
                     "0, -90, 90, 0, 0, 0", "1, 2, 3, 4, 5, 6, 7, 8", "a, b", "[1 2 3]"]),
)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(key=st.sampled_from(FIELD_KEYS), text=TYPED)
def test_any_text_in_any_field_gets_the_loaders_own_issues_shown_at_that_field(key, text):
    """Whatever is typed into whichever field (URDF and gripper keys included), the document's
    check is exactly `core.scenario.parse` of what it holds, and an issue of that key is shown
    under that field."""
    doc = ScenarioDocument(copy.deepcopy(PAPER_DOC), PAPER)
    doc.set_text(key, text)
    chk = doc.check()
    try:
        sc.parse(copy.deepcopy(doc.doc), PAPER)
    except sc.ScenarioError as e:
        assert list(chk.issues) == e.issues
    else:
        assert chk.ok
    for issue in chk.issues:
        if issue.key == key:
            assert issue_target(issue.key) == (key, None)
            assert f"{issue.key}: {issue.message}" in chk.for_field(key)
