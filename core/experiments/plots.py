"""The bench's PNG plots (matplotlib, Agg backend; imported only when plots are made).

Fig. 4 (length per run), Fig. 5 (time per run), the Table 6 convergence curves, the best path of
each planner in 3D per scene, the sensitivity sweep, and, when the arm model gives a joint
trajectory and energy, Fig. 9 (joint angles along the best ACO, EACO and ESACO paths) and Fig. 10
(their energy).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from core.experiments import paper

COLORS = {
    "ACO": "tab:red",
    "EACO": "tab:orange",
    "ESACO": "tab:green",
    "A*": "black",
    "GA": "tab:purple",
    "PSO": "tab:brown",
    "GWO": "tab:pink",
    "WOA": "tab:olive",
    "RRTConnect": "tab:cyan",
    "RRT*": "tab:blue",
    "BIT*": "navy",
}
DPI = 80


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _best(recs: list[dict]) -> dict | None:
    ok = [r for r in recs if r["success"]]
    return min(ok, key=lambda r: (r["length_cm"], r["seed"])) if ok else None


def _save(fig, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight")
    _plt().close(fig)
    return path


def make_plots(cfg, records: list[dict], out: Path) -> tuple[list[tuple[str, Path]], list[str]]:
    from core.experiments.bench import (
        COLONY,
        HEURISTICS,
        LABELS,
        least_clearance_cm,
        within_1pct,
    )

    plt = _plt()
    images: list[tuple[str, Path]] = []
    notes: list[str] = []
    paper_recs = [r for r in records if r["group"] == "paper"]

    # Fig. 4 and Fig. 5: per run.
    for key, ylabel, fname, title, col in (
        (
            "length_cm",
            "path length / cm",
            "fig4_length_per_run.png",
            "Fig. 4: path length per run",
            0,
        ),
        (
            "runtime_s",
            "running time / s",
            "fig5_time_per_run.png",
            "Fig. 5: running time per run",
            1,
        ),
    ):
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.6))
        for ax, h in zip(axes, HEURISTICS):
            for alg in COLONY:
                lab = LABELS[alg]
                rs = sorted(
                    (r for r in paper_recs if r["algorithm"] == alg and r["heuristic"] == h),
                    key=lambda r: r["run"],
                )
                xs = [r["run"] for r in rs]
                ys = [r[key] if r["success"] or key == "runtime_s" else math.nan for r in rs]
                ax.plot(xs, ys, "o-", color=COLORS[lab], label=lab, ms=4)
            ax.set_title(f"ours, heuristic {h}")
            ax.set_xlabel("run")
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
        ax = axes[2]
        for lab, runs in paper.TABLE4.items():
            ax.plot(range(1, 16), [r[col] for r in runs], "s--", color=COLORS[lab], label=lab, ms=4)
        ax.set_title("paper, Table 4")
        ax.set_xlabel("run")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        fig.suptitle(f"{title} ({cfg.paper_scene.name})")
        images.append((title, _save(fig, out / fname)))

    # Table 6: convergence of the best run of each.
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    for ax, h in zip(axes, HEURISTICS):
        for alg in COLONY:
            lab = LABELS[alg]
            b = _best([r for r in paper_recs if r["algorithm"] == alg and r["heuristic"] == h])
            if b is None:
                continue
            ys = [math.nan if v is None else v for v in b["convergence_cm"]]
            w1 = within_1pct(b)
            ax.plot(
                range(1, len(ys) + 1),
                ys,
                color=COLORS[lab],
                label=f"{lab} (seed {b['seed']}, best at {b['iterations_to_best']}, "
                f"1 % at {w1}; paper {paper.ITERATIONS_TO_BEST.get(lab, '?')})",
            )
            if w1:
                ax.plot([w1], [ys[w1 - 1]], "o", color=COLORS[lab], ms=5)
            # The paper's iteration to the best fitness (section 4.2), for comparison.
            if lab in paper.ITERATIONS_TO_BEST:
                ax.axvline(paper.ITERATIONS_TO_BEST[lab], color=COLORS[lab], ls=":", lw=1)
        ax.set_title(f"heuristic {h}")
        ax.set_xlabel("iteration")
        ax.set_ylabel("best length so far / cm (search)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(
        "Table 6: convergence of the best run (lengths scored in the search, before the final "
        "smoothing)\ndot: within 1 % of the final best; dotted: the paper's iteration to best",
        fontsize=10,
        y=1.06,
    )
    images.append(("Table 6: convergence curves", _save(fig, out / "table6_convergence.png")))

    # Eq. 2: length against least clearance, one point per run, the median per weight joined.
    crecs = [r for r in records if r["group"] == "clearance" and r["success"]]
    if crecs:
        fig, ax = plt.subplots(figsize=(6, 4))
        med = []
        for w in sorted({r["value"] for r in crecs}):
            rs = [r for r in crecs if r["value"] == w]
            xs = [least_clearance_cm(r, cfg.paper_scene) for r in rs]
            ys = [r["length_cm"] for r in rs]
            ax.plot(xs, ys, ".", color="tab:green", alpha=0.4, ms=5)
            med.append((float(np.median(xs)), float(np.median(ys)), w))
        ax.plot([m[0] for m in med], [m[1] for m in med], "o-", color="tab:green")
        labels: dict[tuple[float, float], list[str]] = {}
        for x, y, w in med:  # weights that give the same point share one label
            labels.setdefault((round(x, 4), round(y, 4)), []).append(f"{w:g}")
        for (x, y), ws in labels.items():
            ax.annotate(
                "w=" + ", ".join(ws),
                (x, y),
                textcoords="offset points",
                xytext=(4, -10),
                fontsize=8,
            )
        ax.set_xlabel("least clearance to the boxes / cm")
        ax.set_ylabel("path length / cm")
        ax.grid(alpha=0.3)
        ax.set_title(f"Eq. 2: ESACO, length against clearance ({cfg.paper_scene.name})")
        images.append(("Eq. 2: length against clearance", _save(fig, out / "clearance_curve.png")))

    # Best path of each planner, per scene, in 3D.
    n = len(cfg.scenarios)
    fig = plt.figure(figsize=(5.2 * n, 5))
    for k, s in enumerate(cfg.scenarios):
        ax = fig.add_subplot(1, n, k + 1, projection="3d")
        for b in s.obstacles:
            _box(ax, np.array(b.min) * 100, np.array(b.max) * 100)
        labels = sorted(
            {r["label"] for r in records if r["scene"] == s.name and r["group"] != "sensitivity"}
        )
        for lab in labels:
            recs = [
                r
                for r in records
                if r["scene"] == s.name
                and r["label"] == lab
                and r["group"] != "sensitivity"
                and r["heuristic"] in ("", "goal")
            ]
            b = _best(recs)
            if b is None or not b["path_cm"]:
                continue
            p = np.array(b["path_cm"])
            base = lab.split(" ")[0]
            ax.plot(
                p[:, 0],
                p[:, 1],
                p[:, 2],
                color=COLORS.get(base, "gray"),
                lw=1.3,
                label=f"{lab} {b['length_cm']:.1f}",
            )
        st, gl = np.array(s.start.position) * 100, np.array(s.goal.position) * 100
        ax.scatter(*st, color="green", s=30)
        ax.scatter(*gl, color="red", s=30)
        ax.set_title(s.name, fontsize=10)
        ax.set_xlabel("x/cm")
        ax.set_ylabel("y/cm")
        ax.set_zlabel("z/cm")
        ax.legend(fontsize=6, loc="upper left")
    fig.suptitle("Best path of each planner (length in cm; colony with heuristic goal)")
    images.append(("Best paths in 3D", _save(fig, out / "best_paths_3d.png")))

    # Sensitivity: EACO (left axis) and ESACO (right axis), final length, mean ± std.
    sens = [r for r in records if r["group"] == "sensitivity"]
    if sens:
        from core.experiments.bench import SWEEP_SYMBOL

        params = list(dict.fromkeys(r["param"] for r in sens))
        fig, axes = plt.subplots(1, len(params), figsize=(3.8 * len(params), 3.4))
        axes = np.atleast_1d(axes)
        for ax, prm in zip(axes, params):
            twin = None
            for alg, lab in (("eaco", "EACO"), ("esaco", "ESACO")):
                vals = sorted(
                    {r["value"] for r in sens if r["param"] == prm and r["algorithm"] == alg}
                )
                if not vals:
                    continue
                mean, std = [], []
                for v in vals:
                    L = [
                        r["length_cm"]
                        for r in sens
                        if r["param"] == prm
                        and r["algorithm"] == alg
                        and r["value"] == v
                        and r["success"]
                    ]
                    mean.append(np.mean(L) if L else math.nan)
                    std.append(np.std(L, ddof=1) if len(L) > 1 else 0.0)
                if alg == "eaco":
                    a = ax
                else:
                    twin = twin or ax.twinx()
                    a = twin
                a.errorbar(vals, mean, yerr=std, fmt="o-", color=COLORS[lab], capsize=3, ms=4)
                a.set_ylabel(f"{lab} length / cm", color=COLORS[lab])
            ax.set_xlabel(SWEEP_SYMBOL.get(prm, prm))
            ax.grid(alpha=0.3)
        fig.suptitle(
            f"Sensitivity on {cfg.paper_scene.name}: final length, mean ± std over seeds "
            "(EACO left axis, ESACO right axis)"
        )
        fig.tight_layout()
        images.append(("Sensitivity sweep", _save(fig, out / "sensitivity.png")))

    # The any-angle comparison: length / exact optimum against time, a panel per scene.
    from core.experiments.bench import anyangle_table

    rows = anyangle_table(cfg, records).rows
    scenes = list(dict.fromkeys(r[0] for r in rows))
    if scenes:
        fig, axes = plt.subplots(1, len(scenes), figsize=(4.5 * len(scenes), 3.4), squeeze=False)
        for ax, sc in zip(axes[0], scenes):
            for r in (r for r in rows if r[0] == sc):
                ax.plot(r[6] * 1000, r[5], "o", ms=6, label=r[1])
            ax.set_xscale("log")
            ax.set_title(sc)
            ax.set_xlabel("median time / ms")
            ax.set_ylabel("median length / exact optimum")
            ax.grid(alpha=0.3)
            ax.legend(fontsize=7)
        fig.tight_layout()
        images.append(("Any-angle planners", _save(fig, out / "anyangle.png")))

    # Fig. 9 and Fig. 10: the arm along the best ACO/EACO/ESACO paths.
    best = {}
    for alg in COLONY:
        b = _best([r for r in paper_recs if r["algorithm"] == alg and r["heuristic"] == "goal"])
        if b is not None and b.get("joint_trajectory"):
            best[LABELS[alg]] = b
    if not best:
        notes.append(
            "Fig. 9 (joint angles) and Fig. 10 (energy) skipped: no joint trajectory in the "
            "results (the arm model, core/arm, has not given one)."
        )
        return images, notes
    fig, axes = plt.subplots(1, len(best), figsize=(4.5 * len(best), 3.4), squeeze=False)
    for ax, (lab, b) in zip(axes[0], best.items()):
        jt = b["joint_trajectory"]
        t = np.asarray(jt["t_s"])
        q = np.asarray(jt["q_deg"])
        for j in range(q.shape[1]):
            ax.plot(t, q[:, j], label=f"θ{j + 1}")
        ax.set_title(f"{lab} ({b['length_cm']:.1f} cm)")
        ax.set_xlabel("t / s")
        ax.set_ylabel("joint angle / deg")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=2)
    fig.suptitle("Fig. 9: joint angles along the best path (heuristic goal)", y=1.03)
    images.append(("Fig. 9: joint angles", _save(fig, out / "fig9_joint_angles.png")))
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for lab, b in best.items():
        t, e = cumulative_energy(cfg.paper_scene, b["joint_trajectory"])
        if t is None:
            continue
        ax.plot(
            t,
            e,
            color=COLORS[lab],
            label=f"{lab}: {b['energy_j']:.1f} J in {b['duration_s']:.2f} s",
        )
    for lab, (dur, e) in paper.FIG10.items():
        ax.scatter(
            [dur],
            [e],
            marker="x",
            color=COLORS[lab],
            label=f"paper {lab}: {e:.0f} J in {dur:.2f} s",
        )
    ax.set_xlabel("t / s")
    ax.set_ylabel("cumulative motor energy / J")
    ax.set_yscale("log")
    ax.set_ylim(bottom=0.1)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax.set_title("Fig. 10: energy along the best path (paper's totals as x)")
    images.append(("Fig. 10: energy", _save(fig, out / "fig10_energy.png")))
    return images, notes


def cumulative_energy(scenario, jt: dict):
    """Cumulative energy (J) over time along a joint trajectory {t_s, q_deg}: the arm's torques
    (pinocchio RNEA, core.arm.energy) at velocities and accelerations taken by finite differences
    of the samples, integrated as core.arm.energy does. (None, None) without the arm."""
    try:
        from core.arm import pipeline
    except ImportError:
        return None, None
    arm = pipeline.arm_of(scenario)
    t = np.asarray(jt["t_s"], dtype=np.float64)
    if arm is None or t.size < 3:
        return None, None
    q = np.radians(np.asarray(jt["q_deg"], dtype=np.float64))
    qd = np.gradient(q, t, axis=0)
    qdd = np.gradient(qd, t, axis=0)
    payload = scenario.part.mass_kg if scenario.part is not None else 0.0
    tau = arm.torques(q, qd, qdd, payload)
    p = np.sum(np.abs(tau * qd), axis=1)
    e = np.concatenate([[0.0], np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))])
    return t, e


def _box(ax, lo, hi) -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ]
    )
    faces = [
        [v[i] for i in f]
        for f in (
            [0, 1, 2, 3],
            [4, 5, 6, 7],
            [0, 1, 5, 4],
            [2, 3, 7, 6],
            [1, 2, 6, 5],
            [0, 3, 7, 4],
        )
    ]
    ax.add_collection3d(
        Poly3DCollection(faces, facecolor="gray", alpha=0.15, edgecolor="gray", lw=0.5)
    )
