"""Cache keys: the one place they are made (grids, arm masks with their tool boxes, and every file
under `$ESACO_CACHE`, default `.esaco-cache/`).

A cache can change an answer only when two computations whose inputs differ share a key. So a key
here is a hash of a canonical serialization of *everything* the cached value is computed from,
tagged with the kind of value, the version of the value's meaning, and `KEY_VERSION` (the
serialization's own). Scenario inputs are taken by exclusion (`scene_inputs`): every field of the
scenario is part of the key except the few listed as unable to change the value, so a field added
to the scenario later is keyed by default.

The serialization is written here by hand rather than with `json` or `pickle`: JSON rounds floats
through decimal text and cannot tell 1 from 1.0 or a tuple from a list, and pickle's bytes are not
promised to be stable across versions. Floats are keyed by their exact bits (`float.hex`), arrays
by dtype, shape and raw bytes; any other type is refused rather than keyed by a `repr` that might
not show all of it.
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import os
from collections import OrderedDict
from pathlib import Path, PurePath
from typing import Any

import numpy as np

KEY_VERSION = 1  # bump when the serialization below changes


def cache_dir() -> Path:
    """Where caches on disk live: `$ESACO_CACHE`, default `.esaco-cache/` in the current folder."""
    return Path(os.environ.get("ESACO_CACHE", ".esaco-cache"))


def _encode(obj: Any, out: list[bytes]) -> None:
    # Each item: a one-letter type tag, then a length-prefixed or fixed body, so no two different
    # values serialize alike (no separator can be forged by a string's contents).
    if obj is None:
        out.append(b"N")
    elif isinstance(obj, bool):
        out.append(b"T" if obj else b"F")
    elif isinstance(obj, (int, np.integer)) and not isinstance(obj, enum.Enum):
        s = str(int(obj)).encode()
        out.append(b"i%d:" % len(s) + s)
    elif isinstance(obj, (float, np.floating)):
        s = float(obj).hex().encode()
        out.append(b"f%d:" % len(s) + s)
    elif isinstance(obj, str):
        s = obj.encode("utf-8", "surrogatepass")
        out.append(b"s%d:" % len(s) + s)
    elif isinstance(obj, bytes):
        out.append(b"b%d:" % len(obj) + obj)
    elif isinstance(obj, PurePath):
        _encode(("path", str(obj)), out)
    elif isinstance(obj, enum.Enum):
        _encode(("enum", type(obj).__qualname__, obj.name), out)
    elif isinstance(obj, np.ndarray):
        a = np.ascontiguousarray(obj)
        head = f"{a.dtype.str}|{a.shape}".encode()
        out.append(b"a%d:" % len(head) + head)
        out.append(hashlib.sha256(a.view(np.uint8).reshape(-1)).digest())
    elif isinstance(obj, (tuple, list)):
        out.append((b"t" if isinstance(obj, tuple) else b"l") + b"%d:" % len(obj))
        for v in obj:
            _encode(v, out)
    elif isinstance(obj, dict):
        items = sorted(obj.items(), key=lambda kv: repr(kv[0]))
        out.append(b"d%d:" % len(items))
        for k, v in items:
            _encode(k, out)
            _encode(v, out)
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        _encode(("dataclass", f"{cls.__module__}.{cls.__qualname__}"), out)
        _encode({f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}, out)
    elif hasattr(obj, "cache_inputs"):  # says what it is made from (core.arm.urdf.UrdfArm)
        _encode(("object", type(obj).__qualname__, obj.cache_inputs()), out)
    else:
        raise TypeError(f"cache key: cannot serialize a {type(obj).__name__}")


def canonical(obj: Any) -> bytes:
    """The canonical serialization of `obj` (None, bool, int, float, str, bytes, paths, enums,
    numpy arrays, tuples, lists, dicts and dataclasses of these)."""
    out: list[bytes] = []
    _encode(obj, out)
    return b"".join(out)


def key(kind: str, version: int, *inputs: Any) -> str:
    """The key of a value of `kind` (meaning `version`) computed from `inputs`: `kind-<hex>`,
    usable as a file name."""
    h = hashlib.sha256()
    h.update(canonical(("esaco-cache", KEY_VERSION, kind, version, inputs)))
    return f"{kind}-{h.hexdigest()[:32]}"


# The scenario fields that cannot change a grid, a mask or a tool box: the name and the file it
# came from, the file's units (the values are SI already), the planner's parameters, the carried
# part. `arm` is replaced by the resolved arm itself (its file's every number), `start`/`goal` by
# what of them the arm's cells depend on (see `scene_inputs`).
NOT_GEOMETRY = frozenset({"name", "source", "units", "planner", "part", "arm", "start", "goal"})


def scene_inputs(scenario, arm=None) -> dict:
    """Everything of a scenario that its grid (and, with `arm`, an `ArmPreset`, the arm's mask and
    tool boxes) is computed from.

    Without an arm, the start and goal are joined to the grid after it is built and are no input
    of it. With the arm, the gripper's orientation at a cell (and near a box, for the tool boxes)
    is the start-to-goal slerp at its relative position (core.arm.mask.cell_orientations): when
    both ends share their orientation, every cell has exactly that one (the slerp of equal
    rotations is exact), so the orientation is the input; when they differ, the whole start and
    goal poses are.
    """
    from core import geometry

    d: dict[str, Any] = {
        f.name: getattr(scenario, f.name)
        for f in dataclasses.fields(scenario)
        if f.name not in NOT_GEOMETRY
    }
    d["touch_tol"] = geometry.TOUCH_TOL
    if arm is not None:
        d["arm"] = arm
        s, g = scenario.start, scenario.goal
        if s.orientation_rpy == g.orientation_rpy:
            d["orientation"] = s.orientation_rpy
        else:
            d["ends"] = (s, g)
    return d


class Memo:
    """A small in-process cache: at most `size` values, the least recently used dropped first."""

    def __init__(self, size: int):
        self.size = size
        self._d: OrderedDict[str, Any] = OrderedDict()

    def get(self, k: str) -> Any | None:
        v = self._d.get(k)
        if v is not None:
            self._d.move_to_end(k)
        return v

    def put(self, k: str, v: Any) -> Any:
        self._d[k] = v
        self._d.move_to_end(k)
        while len(self._d) > self.size:
            self._d.popitem(last=False)
        return v

    def clear(self) -> None:
        self._d.clear()

    def __contains__(self, k: str) -> bool:
        return k in self._d

    def __len__(self) -> int:
        return len(self._d)
