"""numba's disk cache of the kernels is keyed on all the kernel modules' sources together
(core.jit.drop_stale_cache): a kernel with another module's kernel compiled into it never runs
that module's old code after an edit."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from core import jit

CORE = Path(jit.__file__).resolve().parent

KERNEL_FILES = [
    "colony._walk-135.py311.nbi",
    "colony._walk-135.py311.1.nbc",
    "colony.run_iterations_serial-640.py311.nbi",
    "taut._solve_bends-88.py311.nbi",
    "grid_jit.reachable-12.py311.2.nbc",
    "geometry_jit.segment_free-40.py311.nbi",
]
OTHER_FILES = [
    "metaheuristics._objective-48.py311.nbi",  # a module whose kernels call no other's
    "jitter.f-1.py311.nbi",  # a name that only starts like one of them
    "colony.cpython-311.pyc",  # Python's own bytecode
]


@pytest.fixture
def sources(tmp_path: Path) -> Path:
    src = tmp_path / "src"
    src.mkdir()
    for name in jit.KERNEL_SOURCES:
        shutil.copy(CORE / name, src / name)
    return src


def _fill(cache: Path) -> None:
    cache.mkdir(exist_ok=True)
    for name in KERNEL_FILES + OTHER_FILES:
        (cache / name).write_bytes(b"x")


def test_an_edit_to_one_kernel_module_drops_every_kernel_modules_cached_code(sources, tmp_path):
    cache = tmp_path / "cache"
    _fill(cache)
    key = jit.sources_key(sources)

    # a cache of unknown sources (no stamp): the kernels' code goes, the rest stays
    assert sorted(jit.drop_stale_cache(cache, key)) == sorted(KERNEL_FILES)
    assert sorted(p.name for p in cache.iterdir()) == sorted(OTHER_FILES + [jit.CACHE_STAMP])

    # the same sources: what numba caches next is kept
    _fill(cache)
    assert jit.drop_stale_cache(cache, key) == []
    assert all((cache / n).exists() for n in KERNEL_FILES)

    # an edit to the segment test alone (which core.smoothing's kernels have compiled into them)
    geometry = sources / "geometry_jit.py"
    geometry.write_text(geometry.read_text() + "\n# edited\n")
    edited = jit.sources_key(sources)
    assert edited != key
    assert sorted(jit.drop_stale_cache(cache, edited)) == sorted(KERNEL_FILES)
    assert (cache / jit.CACHE_STAMP).read_text() == edited
    assert all((cache / n).exists() for n in OTHER_FILES)


def test_every_kernel_source_is_in_the_key(sources):
    key = jit.sources_key(sources)
    for name in jit.KERNEL_SOURCES:
        f = sources / name
        before = f.read_bytes()
        f.write_bytes(before + b"\n")
        assert jit.sources_key(sources) != key, name
        f.write_bytes(before)
    assert jit.sources_key(sources) == key
    # and every module with kernels of the project's decorator is a kernel source
    users = {
        p.name
        for p in CORE.rglob("*.py")
        if "from core.jit import" in p.read_text() and "njit" in p.read_text()
    }
    assert users <= set(jit.KERNEL_SOURCES)


def test_a_folder_that_does_not_exist_yet_gets_its_stamp(sources, tmp_path):
    cache = tmp_path / "not" / "yet"
    key = jit.sources_key(sources)
    assert jit.drop_stale_cache(cache, key) == []
    assert (cache / jit.CACHE_STAMP).read_text() == key


def _one_more(x):
    return x + 1


def test_the_kernels_of_this_process_were_checked_before_they_loaded():
    numba = pytest.importorskip("numba")
    from core import colony

    # numba's cache object names its folder where _fresh reads it (an internal attribute)
    probe = numba.njit(cache=True)(_one_more)  # never called: nothing is cached
    assert isinstance(probe._cache._cache_path, str)
    folder = colony._walk._cache._cache_path
    assert folder in jit._CHECKED
    assert (Path(folder) / jit.CACHE_STAMP).read_text() == jit.sources_key()


LOADED_THEN_PLANNED = """
import json, sys
from core import kernels, pipeline, scenario
ok = kernels.load()
from core import planners
planners.warm_up()  # must find them loaded: no warm-up plans
before = {}
import importlib
for full in kernels.ENTRY:
    m, n = full.rsplit(".", 1)
    d = getattr(importlib.import_module(m), n)
    before[full] = len(d.overloads)
r = pipeline.run(scenario.load(sys.argv[1]))
grown = {}
for full in kernels.ENTRY:
    m, n = full.rsplit(".", 1)
    d = getattr(importlib.import_module(m), n)
    misses = sum(d._cache_misses.values())
    if len(d.overloads) != before[full] or misses:
        grown[full] = [before[full], len(d.overloads), misses]
print(json.dumps({"ok": ok, "success": bool(r.result.success), "grown": grown}))
"""


def test_the_kernels_loaded_from_the_cache_are_all_a_plan_of_the_paper_scene_calls():
    """`core.kernels.load` loads, without running anything, every signature a real plan then
    calls (nothing is compiled or loaded during the plan, so its clock holds none of it)."""
    import json
    import subprocess
    import sys

    paper = CORE.parent / "scenarios" / "paper-3-obstacles.toml"
    p = subprocess.run(
        [sys.executable, "-c", LOADED_THEN_PLANNED, str(paper)],
        capture_output=True,
        text=True,
        cwd=CORE.parent,
        timeout=600,
    )
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout.splitlines()[-1])
    assert d["ok"] and d["success"]
    assert d["grown"] == {}
