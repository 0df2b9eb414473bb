"""Caches never change an answer: the clearance case of the arm's mask, in one process and on
disk, and the key helper's own contract (core.cache)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core import cache, planners
from core.arm import mask
from core.scenario import loads


def _scene(clearance_cm: float, start: list[float]):
    return loads(
        f"""
format = "esaco-scenario/1"
[workspace]
min = [0, 0, 0]
max = [25, 25, 25]
resolution = 1.0
clearance = {clearance_cm}
[start]
position = {start}
[goal]
position = [21, 8, 12]
[[obstacles]]
name = "B"
min = [6, 6, 0]
max = [12, 14, 10]
"""
    )


def _clear_memory() -> None:
    planners._GRIDS.clear()
    mask._MEMORY.clear()


@pytest.fixture
def caches(tmp_path, monkeypatch):
    """A fresh on-disk cache folder and empty in-process caches."""
    monkeypatch.setenv("ESACO_CACHE", str(tmp_path / "cache"))
    _clear_memory()
    yield tmp_path / "cache"
    _clear_memory()


def _fresh(scenario, tmp_path, monkeypatch, name: str):
    """The answer with nothing cached."""
    monkeypatch.setenv("ESACO_CACHE", str(tmp_path / f"fresh-{name}"))
    _clear_memory()
    return planners.plan(scenario, "astar")


def _same(a, b) -> None:
    assert (a.success, a.message) == (b.success, b.message)
    np.testing.assert_array_equal(a.waypoints, b.waypoints)
    assert a.path_length == b.path_length or not (
        math.isfinite(a.path_length) or math.isfinite(b.path_length)
    )


# A start 1.4 cm from the box: free at clearance 0.5, inside it at clearance 4. With the mask keyed
# without the clearance, the cells near the box stayed "not free" from the clearance-4 plan and
# the second plan said "the start cannot be joined to any free grid cell".
WIDE = _scene(4.0, [1, 20, 1])
NARROW = _scene(0.5, [4.6, 10, 1])


def test_mask_cache_keeps_clearance_apart_in_one_process(caches, tmp_path, monkeypatch):
    planners.plan(WIDE, "astar")
    cached = planners.plan(NARROW, "astar")
    assert cached.success, cached.message
    _same(cached, _fresh(NARROW, tmp_path, monkeypatch, "narrow"))


def test_mask_cache_keeps_clearance_apart_on_disk(caches, tmp_path, monkeypatch):
    planners.plan(WIDE, "astar")
    assert any(caches.glob("arm-mask-*.npy"))
    _clear_memory()  # as a new process: only the files are left
    cached = planners.plan(NARROW, "astar")
    assert cached.success, cached.message
    _same(cached, _fresh(NARROW, tmp_path, monkeypatch, "narrow"))


def test_disk_cache_gives_the_answer_it_was_computed_with(caches, tmp_path, monkeypatch):
    first = planners.plan(NARROW, "astar")
    _clear_memory()
    again = planners.plan(NARROW, "astar")
    _same(first, again)


def test_canonical_tells_apart_what_equality_would_not():
    # 1 and 1.0, a tuple and a list, 0.0 and -0.0, and a string that spells another's encoding.
    assert cache.key("k", 1, 1) != cache.key("k", 1, 1.0)
    assert cache.key("k", 1, (1, 2)) != cache.key("k", 1, [1, 2])
    assert cache.key("k", 1, 0.0) != cache.key("k", 1, -0.0)
    assert cache.key("k", 1, ("a", "b")) != cache.key("k", 1, ("ab",))
    assert cache.key("k", 1, 0.1) != cache.key("k", 1, math.nextafter(0.1, 1.0))
    assert cache.key("k", 1, np.zeros(3)) != cache.key("k", 1, np.zeros(3, np.float32))
    assert cache.key("k", 1, np.zeros((2, 3))) != cache.key("k", 1, np.zeros((3, 2)))
    assert cache.key("k", 1, "x") != cache.key("k", 2, "x")
    assert cache.key("k", 1, "x") != cache.key("j", 1, "x")
    assert cache.key("k", 1, {"a": 1, "b": 2}) == cache.key("k", 1, {"b": 2, "a": 1})


def test_canonical_refuses_what_it_cannot_key_exactly():
    with pytest.raises(TypeError):
        cache.canonical(object())
    with pytest.raises(TypeError):
        cache.canonical({1, 2})


def test_memo_drops_the_least_recently_used():
    m = cache.Memo(2)
    m.put("a", 1)
    m.put("b", 2)
    assert m.get("a") == 1  # "a" is now the most recent
    m.put("c", 3)
    assert "b" not in m and "a" in m and "c" in m
