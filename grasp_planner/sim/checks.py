"""What each simulator can build: the object shapes, checked before any work."""

from __future__ import annotations

from grasp_planner.errors import InputError

#: The object shapes each simulator builds: MuJoCo has a geom for the primitives (a mesh
#: would collide as its convex hull), Drake takes a mesh as a rigid hydroelastic surface
SIMULATOR_SHAPES: dict[str, tuple[str, ...]] = {
    "mujoco": ("sphere", "box", "cylinder"),
    "drake": ("sphere", "box", "cylinder", "mesh"),
}


def check_handoff(scene, flag: str, engine: str = "mujoco") -> None:
    """InputError, before any work, if the simulator ``engine`` cannot build ``scene``'s
    object: no shape, or a shape it has no geometry for (:data:`SIMULATOR_SHAPES`)."""
    shapes = SIMULATOR_SHAPES[engine]
    what = "Drake geometry" if engine == "drake" else "MuJoCo geom"
    shape = scene.object.shape
    if shape is None:
        raise InputError(f"{flag}: {scene.source}: object.shape: the simulation needs the "
                         "object's shape")
    if shape.kind not in shapes:
        raise InputError(f"{flag}: {scene.source}: object.shape: a {shape.kind} has no {what} "
                         f"here (only {', '.join(shapes)})")


__all__ = ["SIMULATOR_SHAPES", "check_handoff"]
