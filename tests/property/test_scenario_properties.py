"""Property tests on scenario files: round trip, and no input ever gives a traceback."""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core import scenario as sc
from esaco_tui.cli import main

ROOT = Path(__file__).resolve().parents[2]
PAPER_TEXT = (ROOT / "scenarios" / "paper-3-obstacles.toml").read_text()

coord = st.decimals(min_value=-50, max_value=50, places=3, allow_nan=False).map(float)


@st.composite
def valid_scenarios(draw):
    units = draw(st.sampled_from(["cm", "mm", "m"]))
    lo = [draw(coord) for _ in range(3)]
    hi = [a + draw(st.decimals(min_value=1, max_value=40, places=2).map(float)) for a in lo]
    res = draw(st.decimals(min_value="0.05", max_value=5, places=2).map(float))
    boxes = []
    for i in range(draw(st.integers(0, 3))):
        b_lo = [draw(coord) for _ in range(3)]
        b_hi = [
            a + draw(st.decimals(min_value="0.1", max_value=5, places=2).map(float)) for a in b_lo
        ]
        boxes.append({"name": f"box{i}", "min": b_lo, "max": b_hi})
    doc = {
        "format": sc.FORMAT,
        "name": draw(st.text("abc-_xyz", min_size=1, max_size=8)),
        "units": units,
        "workspace": {
            "min": lo,
            "max": hi,
            "resolution": res,
            "clearance": draw(st.sampled_from([0, 0.1, 0.25])),
        },
        "start": {"position": lo},
        "goal": {"position": hi},
        "obstacles": boxes,
        "planner": {
            "ants": draw(st.integers(1, 50)),
            "omega": draw(st.sampled_from([0.0, 0.3, 1.0])),
        },
    }
    if draw(st.booleans()):
        doc["part"] = {"size": 2.5, "mass_kg": 0.5}
    if draw(st.booleans()):
        doc["start"]["orientation_rpy_deg"] = [180, 0, draw(st.sampled_from([0, 45, -90]))]
    return doc


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_scenarios())
def test_save_then_load_gives_back_the_same_scenario(tmp_path_factory, doc):
    try:
        s = sc.parse(doc, "gen.toml")
    except sc.ScenarioError:
        return  # e.g. a start inside a random box: rejected, which is fine here
    path = tmp_path_factory.mktemp("rt") / "s.toml"
    sc.save(s, path)
    back = sc.load(path)
    assert back == s
    assert sc.dumps(back) == sc.dumps(s)


def mutate(text: str, data) -> str:
    lines = text.splitlines()
    op = data.draw(st.sampled_from(["delete", "replace_value", "insert", "truncate", "garbage"]))
    i = data.draw(st.integers(0, len(lines) - 1))
    if op == "delete":
        del lines[i]
    elif op == "replace_value" and "=" in lines[i]:
        key = lines[i].split("=")[0]
        value = data.draw(
            st.sampled_from(
                [
                    '"x"',
                    "-1",
                    "0",
                    "1e400",
                    "[1, 2]",
                    "[]",
                    "true",
                    "{a = 1}",
                    "[1, 2, 3, 4]",
                    "nan",
                    "1e-30",
                ]
            )
        )
        lines[i] = f"{key}= {value}"
    elif op == "insert":
        lines.insert(
            i,
            data.draw(
                st.sampled_from(
                    [
                        "[planner]",
                        "[[obstacles]]",
                        "x = 1",
                        "name = 3",
                        "[arm]",
                        "min = [1,1,1]",
                        "max = [0,0,0]",
                    ]
                )
            ),
        )
    elif op == "truncate":
        return "\n".join(lines)[: data.draw(st.integers(0, len(text)))]
    else:
        lines[i] = data.draw(st.text(max_size=20))
    return "\n".join(lines) + "\n"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_malformed_scenario_files_never_give_a_traceback(tmp_path_factory, data):
    text = mutate(PAPER_TEXT, data)
    f = tmp_path_factory.mktemp("m") / "m.toml"
    f.write_text(text)
    out_buf, err_buf = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out_buf), contextlib.redirect_stderr(err_buf):
        code = main(["check", str(f)])
    out, err = out_buf.getvalue(), err_buf.getvalue()
    assert "Traceback" not in out + err
    if code == 2:
        lines = err.strip().splitlines()
        assert lines and all(line.startswith(f"esaco: {f}: ") for line in lines), err
    else:
        assert code in (0, 1) and err == ""


def test_bad_input_exits_2_with_one_line_from_the_real_command(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text(PAPER_TEXT.replace("max = [7, 12, 8]", "max = [2, 12, 8]"))
    for cmd in (["check", str(f)], ["plan", str(f)]):
        p = subprocess.run(
            [sys.executable, "-m", "esaco_tui.cli", *cmd], capture_output=True, text=True
        )
        assert p.returncode == 2
        assert p.stderr.strip().count("\n") == 0
        assert f"{f}: obstacles[0] (B1): min (3, 8, 0) must be below max (2, 12, 8)" in p.stderr


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_scenarios(), valid_scenarios())
def test_saving_one_scenario_over_another_file_gives_back_the_new_one(
    tmp_path_factory, first, second
):
    try:
        a, b = sc.parse(first, "a.toml"), sc.parse(second, "b.toml")
    except sc.ScenarioError:
        return
    path = tmp_path_factory.mktemp("over") / "s.toml"
    path.write_text(PAPER_TEXT)  # a file with comments, then a written one, then another
    sc.save(a, path)
    assert sc.load(path) == a
    sc.save(b, path)
    assert sc.load(path) == b
