#!/usr/bin/env python3
"""A picture of a recording, drawn from the data read back from the .rrd file (not from the plan):
the cell with its boxes, the raw and final paths and the arm at a few instants; the colony's
convergence; the joint angles over time.

    .venv/bin/esaco plan scenarios/paper-3-obstacles.toml --record /tmp/paper.rrd
    .venv/bin/python scripts/plot_recording.py /tmp/paper.rrd docs/img/recording.png [--run esaco-1]
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow as pa  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402


def read(path: Path) -> dict[str, dict[str, list]]:
    """entity -> component -> [(time or None, value)], every row of the file's recording."""
    out: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    for c in RrdReader(path).store().stream().to_chunks():
        rb = c.to_record_batch()
        tl = next((n for n in ("time", "iteration") if n in rb.schema.names), None)
        times = [None] * rb.num_rows
        if tl:
            col = rb.column(tl)
            if pa.types.is_duration(col.type):
                times = [v / 1e9 for v in col.cast(pa.int64()).to_pylist()]
            else:
                times = col.to_pylist()
        for name in rb.schema.names:
            if ":" in name:
                out[c.entity_path][name] += list(zip(times, rb.column(name).to_pylist()))
    return out


def series(data, entity: str) -> tuple[np.ndarray, np.ndarray]:
    rows = sorted((t, v[0]) for t, v in data[entity]["Scalars:scalars"])
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def box_faces(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array(
        [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]]
        + [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]
    )
    idx = [[0, 1, 2, 3], [4, 5, 6, 7], [0, 1, 5, 4], [2, 3, 7, 6], [1, 2, 6, 5], [0, 3, 7, 4]]
    return [v[i] for i in idx]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("rrd", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--run", help="which run (default: the first)")
    args = ap.parse_args()
    data = read(args.rrd)
    runs = sorted({e.split("/")[2] for e in data if e.startswith("/runs/")})
    if not runs:
        print(f"plot_recording: {args.rrd}: no run recorded", file=sys.stderr)
        return 1
    run = args.run or runs[0]
    root = f"/runs/{run}"

    fig = plt.figure(figsize=(14, 7), dpi=100)
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    name = data["/cell/workspace"]["Boxes3D:labels"][0][1][0]
    ax.set_title(f"{name}: {run} (read back from {args.rrd.name})")
    obs = data["/cell/obstacles"]
    centers = np.array(obs["Boxes3D:centers"][0][1])
    half = np.array(obs["Boxes3D:half_sizes"][0][1])
    labels = obs["Boxes3D:labels"][0][1]
    for c, h, label in zip(centers, half, labels):
        ax.add_collection3d(
            Poly3DCollection(
                box_faces(c - h, c + h), facecolor=(0.8, 0.35, 0.25, 0.35), edgecolor="k", lw=0.4
            )
        )
        ax.text(*(c + [0, 0, h[2] + 0.6]), label, ha="center")
    ws_c = np.array(data["/cell/workspace"]["Boxes3D:centers"][0][1][0])
    ws_h = np.array(data["/cell/workspace"]["Boxes3D:half_sizes"][0][1][0])
    for key, style, label in (
        ("waypoints", dict(color="#9696dc", lw=1.0, ls="--"), "raw grid path"),
        ("path", dict(color="#1e6eff", lw=2.4), "final path"),
    ):
        if f"{root}/{key}" in data:
            p = np.array(data[f"{root}/{key}"]["LineStrips3D:strips"][0][1][0])
            ax.plot(p[:, 0], p[:, 1], p[:, 2], label=label, **style)
    for key, color in (("start", "#3cb44b"), ("goal", "#e6194b")):
        p = np.array(data[f"/cell/{key}"]["Points3D:positions"][0][1][0])
        ax.scatter(*p, color=color, s=40, depthshade=False)
        ax.text(*(p + [0, 0, 1.0]), key, color=color)
    lo, hi = ws_c - ws_h, ws_c + ws_h
    arm = data.get(f"{root}/arm/links")
    if arm:
        rows = sorted(arm["LineStrips3D:strips"], key=lambda r: r[0])
        picks = np.linspace(0, len(rows) - 1, 4).round().astype(int)
        for k, i in enumerate(picks):
            pts = np.array(rows[i][1][0])
            lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
            ax.plot(
                pts[:, 0],
                pts[:, 1],
                pts[:, 2],
                "-o",
                color=plt.cm.autumn(k / 4),
                ms=2.5,
                lw=2.0,
                label=f"arm at t = {rows[i][0]:.2f} s",
            )
    lo[2] = min(lo[2], 0.0)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]))
    ax.set_xlabel("x / cm")
    ax.set_ylabel("y / cm")
    ax.set_zlabel("z / cm")
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=24, azim=-58)
    ax.legend(loc="upper left", fontsize=8, bbox_to_anchor=(0.0, 1.0))

    axc = fig.add_subplot(2, 2, 2)
    if f"{root}/convergence" in data:
        it, best = series(data, f"{root}/convergence")
        axc.step(it, best, where="post", color="#1e6eff")
    axc.set(xlabel="iteration", ylabel="best length / cm", title="convergence")
    axc.grid(alpha=0.3)
    axj = fig.add_subplot(2, 2, 4)
    for j in range(1, 7):
        e = f"{root}/joints/q{j}"
        if e in data:
            t, q = series(data, e)
            axj.plot(t, q, label=f"q{j}")
    axj.set(xlabel="time / s", ylabel="angle / deg", title="joint angles")
    axj.grid(alpha=0.3)
    if axj.lines:
        axj.legend(ncol=1, fontsize=8, loc="center left", bbox_to_anchor=(1.0, 0.5))
    fig.tight_layout()
    args.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.png)
    print(f"wrote {args.png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
