"""Tables as plain data (a header and rows), written as Markdown and CSV."""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path


@dataclass
class Table:
    name: str  # file stem, e.g. "table5_summary"
    title: str
    header: list[str]
    rows: list[list]
    note: str = ""
    time_columns: tuple[str, ...] = ()  # columns that hold wall-clock times (not reproducible)

    def without_times(self) -> list[list]:
        keep = [i for i, h in enumerate(self.header) if h not in self.time_columns]
        return [[r[i] for i in keep] for r in self.rows]


def fmt(v, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "inf"
        return f"{v:.{digits}f}"
    return str(v)


def markdown(t: Table) -> str:
    out = [f"### {t.title}", ""]
    out.append("| " + " | ".join(t.header) + " |")
    aligns = []
    for i, _ in enumerate(t.header):
        numeric = any(isinstance(r[i], int | float) and not isinstance(r[i], bool) for r in t.rows)
        aligns.append("---:" if numeric else "---")
    out.append("|" + "|".join(aligns) + "|")
    for r in t.rows:
        out.append("| " + " | ".join(fmt(v) for v in r) + " |")
    if t.note:
        out += ["", t.note]
    return "\n".join(out) + "\n"


def write(t: Table, out_dir: Path) -> tuple[Path, Path]:
    md = out_dir / f"{t.name}.md"
    md.write_text(markdown(t))
    cs = out_dir / f"{t.name}.csv"
    with cs.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(t.header)
        for r in t.rows:
            w.writerow(
                ["" if v is None else (f"{v:.6g}" if isinstance(v, float) else v) for v in r]
            )
    return md, cs
