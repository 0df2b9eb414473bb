"""Write scenarios/meshes/fixture.stl: a ring standing on its edge 1.5 cm above the floor (a
torus, outer radius 6 cm, tube radius 1.5 cm, its axis along y), in centimetres, the units of
scenarios/mesh-fixture.toml. trimesh makes it; it is one closed (watertight) mesh."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

OUT = Path(__file__).resolve().parent.parent / "scenarios" / "meshes" / "fixture.stl"


def fixture() -> trimesh.Trimesh:
    ring = trimesh.creation.torus(
        major_radius=4.5, minor_radius=1.5, major_sections=48, minor_sections=16
    )
    # stand it up: its axis along y, its lowest point 1.5 cm above the floor
    ring.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    ring.apply_translation([0.0, 0.0, 6.0 + 1.5])
    return ring


def main() -> None:
    m = fixture()
    assert m.is_watertight
    OUT.parent.mkdir(parents=True, exist_ok=True)
    m.export(OUT)
    print(f"wrote {OUT} ({len(m.faces)} triangles, bounds {m.bounds.tolist()})")


if __name__ == "__main__":
    main()
