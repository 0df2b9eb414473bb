"""Scenario text from flat "table.key" -> TOML value items (for the tests that write files)."""

from __future__ import annotations


def toml_of(items: dict[str, str]) -> str:
    """Top-level keys first, then one table per prefix (`obstacles` as an array of tables)."""
    tables: dict[str, list[str]] = {}
    top = []
    for k, v in items.items():
        if "." in k:
            t, key = k.split(".", 1)
            tables.setdefault(t, []).append(f"{key} = {v}")
        else:
            top.append(f"{k} = {v}")
    out = "\n".join(top) + "\n"
    for t, lines in tables.items():
        out += f"\n{'[[obstacles]]' if t == 'obstacles' else f'[{t}]'}\n" + "\n".join(lines) + "\n"
    return out
