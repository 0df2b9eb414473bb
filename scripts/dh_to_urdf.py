"""Write the URDF of a D-H arm preset: `python scripts/dh_to_urdf.py [paper-6dof]`.

The output, core/arms/NAME.urdf, is committed; tests/arm/test_urdf.py checks that it is what
this script writes today and that its FK equals the D-H FK.
"""

from __future__ import annotations

import sys
from pathlib import Path

from core.arm.preset import PRESET_DIR, load_preset
from core.arm.urdf import dh_to_urdf


def main(argv: list[str]) -> int:
    name = argv[0] if argv else "paper-6dof"
    out = Path(PRESET_DIR) / f"{name}.urdf"
    out.write_text(dh_to_urdf(load_preset(name)), encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
