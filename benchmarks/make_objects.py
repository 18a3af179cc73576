"""The everyday meshes of the standard search set (``python benchmarks/make_objects.py``).

Three closed, non-convex meshes of more than 20 000 triangles each, in metres, centred on
their bounding box's centre, written to benchmarks/objects/ as binary STL:

- ``mug.stl``: a revolved mug, 80 mm across and 95 mm tall, 4 mm wall, 6 mm bottom, with a
  handle (a half torus of 5 mm tube radius and 22 mm ring radius) on its side;
- ``banana.stl``: a bent capsule, a circular arc of 110 mm radius over 75° (tube radius
  17 mm) closed by two half-spheres;
- ``bottle.stl``: a revolved bottle, 64 mm across, 170 mm tall, a shoulder and a 26 mm neck.

The solids are made with ``manifold3d`` (booleans and revolutions that stay closed; trimesh
has no boolean engine of its own), so only this script needs it; the meshes themselves are
shipped. Deterministic: running it again writes the same bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent / "objects"
MIN_TRIANGLES = 20_000
SEGMENTS = 256  # circular segments of every revolution (the triangle count follows)


def _revolve(profile: list[tuple[float, float]], segments: int = SEGMENTS):
    """The solid of revolution about z of a closed (r, z) polygon (r ≥ 0)."""
    import manifold3d as mf

    return mf.Manifold.revolve(mf.CrossSection([profile]), segments)


def mug():
    import manifold3d as mf

    r, h, wall, bottom = 0.040, 0.095, 0.004, 0.006
    body = _revolve([(0.0, 0.0), (r, 0.0), (r, h), (r - wall, h), (r - wall, bottom),
                     (0.0, bottom)])
    # handle: a torus in the xz plane about the point (r + 6 mm, 0, h / 2), its inner half
    # cut away by the body's cavity below
    ring, tube = 0.022, 0.005
    torus = mf.Manifold.revolve(mf.CrossSection.circle(tube, 64).translate((ring, 0.0)),
                                SEGMENTS)
    handle = torus.rotate((90.0, 0.0, 0.0)).translate((r + 0.006, 0.0, h / 2))
    cavity = mf.Manifold.cylinder(h, r - wall, r - wall, SEGMENTS).translate((0, 0, bottom))
    return (body + handle) - cavity


def banana():
    import manifold3d as mf

    arc, tube, degrees = 0.110, 0.017, 75.0
    bent = mf.Manifold.revolve(mf.CrossSection.circle(tube, 64).translate((arc, 0.0)),
                               160, degrees)
    ends = [mf.Manifold.sphere(tube, 64).translate((arc * math.cos(math.radians(a)),
                                                    arc * math.sin(math.radians(a)), 0.0))
            for a in (0.0, degrees)]
    return bent + ends[0] + ends[1]


def bottle():
    r, neck = 0.032, 0.013
    profile = [(0.0, 0.0), (r - 0.004, 0.0), (r, 0.004), (r, 0.115)]
    # the shoulder: a quarter-ellipse from the body to the neck, 30 mm tall
    profile += [(neck + (r - neck) * math.cos(t), 0.115 + 0.030 * math.sin(t))
                for t in np.linspace(0.0, math.pi / 2, 24)[1:]]
    profile += [(neck, 0.165), (neck + 0.0015, 0.166), (neck + 0.0015, 0.170), (0.0, 0.170)]
    return _revolve(profile, 400)


def to_trimesh(solid) -> trimesh.Trimesh:
    """The manifold as a trimesh, centred on its bounding box's centre, refined until it
    has at least :data:`MIN_TRIANGLES` triangles."""
    while solid.num_tri() < MIN_TRIANGLES:
        solid = solid.refine(2)
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties[:, :3], float),
                           np.asarray(out.tri_verts, np.int64), process=True)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    return mesh


OBJECTS = {"mug": mug, "banana": banana, "bottle": bottle}


def main() -> int:
    HERE.mkdir(exist_ok=True)
    for name, make in OBJECTS.items():
        mesh = to_trimesh(make())
        path = HERE / f"{name}.stl"
        path.write_bytes(trimesh.exchange.stl.export_stl(mesh))
        print(f"{path.relative_to(HERE.parent.parent)}: {len(mesh.faces)} triangles, "
              f"{np.round(mesh.extents * 1e3, 1).tolist()} mm, convex {mesh.is_convex}, "
              f"volume {mesh.volume * 1e6:.1f} cm^3")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
