"""Write the example mesh object robots/meshes/hex_prism.stl (run: ``python robots/make_mesh.py``).

A hexagonal prism, 60 mm across the corners (52 mm across the flats, 30 mm faces) and
140 mm long along its z axis, centred on the origin: 12 triangles on the sides, 4 on
each end. Made by ``trimesh.creation.cylinder`` with 6 sections, so nothing is
downloaded; deterministic (running it again writes the same bytes). The STL is in
metres. ``allegro_hex_prism.yaml`` grasps it with ``configuration: auto``.
"""

from __future__ import annotations

from pathlib import Path

import trimesh

HERE = Path(__file__).resolve().parent
RADIUS = 0.03  # [m] centre to corner
LENGTH = 0.14  # [m]


def main() -> int:
    mesh = trimesh.creation.cylinder(radius=RADIUS, height=LENGTH, sections=6)
    assert mesh.is_watertight and mesh.is_convex
    out = HERE / "meshes" / "hex_prism.stl"
    out.parent.mkdir(exist_ok=True)
    out.write_bytes(trimesh.exchange.stl.export_stl(mesh))
    print(f"{out.relative_to(HERE.parent)}: {len(mesh.faces)} triangles, "
          f"volume {mesh.volume * 1e6:.1f} cm^3")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
