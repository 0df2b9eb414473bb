"""Snapshot tests of the main screens (pytest-textual-snapshot; the SVGs are in __snapshots__).

Update them after an intended change of the look with `pytest tests/tui --snapshot-update`.
"""

from __future__ import annotations

import pytest

from core import planners
from esaco_tui.app import EsacoApp
from esaco_tui.data.document import ScenarioDocument
from tests.tui.conftest import REPO

SIZE = (120, 40)


@pytest.fixture
def paper_app(monkeypatch):
    monkeypatch.chdir(REPO)  # the title shows the path as given: keep it relative
    # the runs tab lists the registry: pin it to the paper's planners, so a planner added to
    # the registry later does not change the picture
    paper_planners = {k: planners.PLANNERS[k] for k in ("aco", "eaco", "esaco", "astar")}
    monkeypatch.setattr(planners, "PLANNERS", paper_planners)
    return EsacoApp(
        ScenarioDocument.open("scenarios/paper-3-obstacles.toml"), record_dir="recordings"
    )


def test_snapshot_scenario_editor(paper_app, snap_compare):
    assert snap_compare(paper_app, terminal_size=SIZE)


def test_snapshot_scenario_editor_with_an_invalid_obstacle(paper_app, snap_compare):
    async def edit(pilot):
        paper_app.query_one("#ob-max").value = "2, 12, 8"
        await pilot.pause()

    assert snap_compare(paper_app, terminal_size=SIZE, run_before=edit)


def test_snapshot_runs_tab(paper_app, snap_compare):
    assert snap_compare(paper_app, terminal_size=SIZE, press=["f6"])


def test_snapshot_board_tab(paper_app, snap_compare):
    assert snap_compare(paper_app, terminal_size=SIZE, press=["f7"])


def test_snapshot_help_screen(paper_app, snap_compare):
    assert snap_compare(paper_app, terminal_size=SIZE, press=["f1"])


def test_snapshot_board_tab_at_80x24_shows_stop_and_send(paper_app, snap_compare):
    assert snap_compare(paper_app, terminal_size=(80, 24), press=["f7"])
