"""Write what is generated from the scenario format's declaration (core/schema.py):

- docs/esaco-scenario.schema.json, the JSON Schema that TOML language servers (taplo, Even Better
  TOML) read: `#:schema ./docs/esaco-scenario.schema.json` on a scenario's first line, or an
  association in the editor's settings;
- the key table of docs/scenario-format.md and the per-key bounds of docs/limits.md, between
  their `<!-- generated ... -->` markers.

    python scripts/scenario_schema.py          # rewrite the files
    python scripts/scenario_schema.py --check  # exit 1 when a committed file differs

tests/unit/test_schema.py checks the committed files against `expected()`.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from core import schema  # noqa: E402

SCHEMA_FILE = ROOT / "docs" / "esaco-scenario.schema.json"
BLOCKS = {  # file -> (block name, content)
    ROOT / "docs" / "scenario-format.md": ("keys", schema.markdown_keys),
    ROOT / "docs" / "limits.md": ("key bounds", schema.markdown_limits),
}


def begin(name: str) -> str:
    return f"<!-- generated: {name} (scripts/scenario_schema.py from core/schema.py) -->"


def end(name: str) -> str:
    return f"<!-- end of generated: {name} -->"


def replace_block(text: str, name: str, content: str) -> str:
    """`text` with the lines between its begin and end markers of `name` set to `content`."""
    b, e = begin(name), end(name)
    if text.count(b) != 1 or text.count(e) != 1:
        raise ValueError(f"the markers of the generated {name!r} block are not there once")
    head, rest = text.split(b)
    _, tail = rest.split(e)
    return f"{head}{b}\n{content}{e}{tail}"


def schema_text() -> str:
    return json.dumps(schema.json_schema(), indent=2, ensure_ascii=False) + "\n"


def expected() -> dict[Path, str]:
    """Every generated file as it should be committed."""
    out = {SCHEMA_FILE: schema_text()}
    for path, (name, make) in BLOCKS.items():
        out[path] = replace_block(path.read_text(encoding="utf-8"), name, make())
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="only say which files differ")
    args = ap.parse_args(argv)
    stale = []
    for path, text in expected().items():
        old = path.read_text(encoding="utf-8") if path.exists() else None
        if old == text:
            continue
        stale.append(path)
        if not args.check:
            path.write_text(text, encoding="utf-8")
    for path in stale:
        verb = "differs from the declaration" if args.check else "written"
        print(f"{path.relative_to(ROOT)}: {verb}")
    return 1 if (args.check and stale) else 0


if __name__ == "__main__":
    sys.exit(main())
