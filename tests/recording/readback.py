"""Read an `.rrd` file back with rerun's own reader (`rerun.chunk.RrdReader`): entity paths,
the rows of one component in time order, and the views of the last blueprint stored in it."""

from __future__ import annotations

import warnings
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader


def chunks(path: Path, *, footer: bool = True) -> list:
    """Every chunk of the file's recording. With `footer`, through `.store()`, which needs the
    footer that a clean close writes; without, through `.stream()`, which reads any prefix."""
    if footer:
        return RrdReader(path).store().stream().to_chunks()
    with warnings.catch_warnings():  # "RRD file has no footer": expected here
        warnings.simplefilter("ignore")
        return RrdReader(path).stream().to_chunks()


def entities(path: Path, *, footer: bool = True) -> set[str]:
    return {c.entity_path for c in chunks(path, footer=footer) if not c.is_empty}


def rows(path: Path, entity: str, component: str, timeline: str | None = None, *, footer=True):
    """(times, values) of one component of one entity: one value per row, sorted by `timeline`
    (times is None for static data)."""
    times, values = [], []
    for c in chunks(path, footer=footer):
        if c.entity_path != entity:
            continue
        rb = c.to_record_batch()
        if component not in rb.schema.names:
            continue
        vals = rb.column(component).to_pylist()
        if timeline is None:
            values += vals
            continue
        if timeline not in rb.schema.names:
            continue
        col = rb.column(timeline)
        if pa.types.is_duration(col.type):  # nanoseconds, read as such (timedelta keeps only us)
            times += [v / 1e9 for v in col.cast(pa.int64()).to_pylist()]
        else:
            times += col.to_pylist()
        values += vals
    if timeline is None:
        return None, values
    order = np.argsort(np.asarray(times, dtype=np.float64), kind="stable")
    return [times[i] for i in order], [values[i] for i in order]


def scalars(
    path: Path, entity: str, timeline: str, *, footer=True
) -> tuple[np.ndarray, np.ndarray]:
    t, v = rows(path, entity, "Scalars:scalars", timeline, footer=footer)
    return np.asarray(t, dtype=np.float64), np.asarray([x[0] for x in v], dtype=np.float64)


def blueprint_views(path: Path) -> list[dict]:
    """The views of the blueprint sent last (the active one): class, name, contents;
    plus the time panel's timeline under the key "timeline" of every view."""
    reader = RrdReader(path)
    bps = reader.blueprints()
    assert bps, f"{path}: no blueprint stored"

    def sent_at(store) -> int:  # each blueprint sent is a store of its own; the last one counts
        return max(
            max(c.to_record_batch().column("log_time").cast(pa.int64()).to_pylist())
            for c in reader.stream(store=store).to_chunks()
        )

    last = max(bps, key=sent_at)
    views: dict[str, dict] = defaultdict(dict)
    timeline = None
    for c in reader.stream(store=last).to_chunks():
        rb = c.to_record_batch()
        ep = c.entity_path
        for name in rb.schema.names:
            val = rb.column(name).to_pylist()[-1]
            if name == "ViewBlueprint:class_identifier":
                views[ep]["class"] = val[0] if isinstance(val, list) else val
            elif name == "ViewBlueprint:display_name":
                views[ep]["name"] = val[0] if isinstance(val, list) else val
            elif name == "ViewContents:query":
                views[ep.rsplit("/", 1)[0]]["contents"] = list(val)
            elif name == "TimePanelBlueprint:timeline":
                timeline = val[0] if isinstance(val, list) else val
    out = [v for v in views.values() if "class" in v]
    for v in out:
        v["timeline"] = timeline
    return out
