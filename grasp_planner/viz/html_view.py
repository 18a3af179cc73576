"""The grasp as one self-contained HTML page (plotly, JavaScript inlined: opens offline).

Drawn from a :class:`~grasp_planner.analysis.result.PlanResult`: the hand from its URDF visual
geometry at the planned configuration q (Pinocchio ``buildGeomFromUrdf(VISUAL)``,
meshes read with ``trimesh``, placed at oMg(q)), the pads found from the collision
geometry (:mod:`grasp_planner.robot.pad_geometry`), the object's shape, each contact's
frame (t1 red, t2 green, n blue), friction cone and force arrow, with hover text
giving α, f_n, ‖f_t‖, m_n, A and the margin. A hand without visual geometry is drawn
as its skeleton (:func:`grasp_planner.viz.geometry3d.hand_skeleton`).

Needs the ``viz`` extra (plotly, trimesh: :func:`~grasp_planner.errors.install_hint`).
"""

from __future__ import annotations

import functools
import html
import os
from pathlib import Path
from typing import Any

import numpy as np

from grasp_planner.analysis.result import PlanResult
from grasp_planner.errors import install_hint, require_modules
from grasp_planner.viz.geometry3d import (
    Mesh,
    cone_mesh,
    force_arrows,
    hand_skeleton,
    object_mesh,
    scene_size,
)

INSTALL_HINT = install_hint("viz")


def require_viz() -> None:
    """Raise :class:`~grasp_planner.errors.MissingExtraError` (an :class:`InputError`) naming
    the install command when plotly or trimesh is missing."""
    require_modules("--html", "viz", ("plotly", "trimesh"))


@functools.cache
def _load_mesh(path: str) -> Mesh:
    import trimesh

    loaded: Any = trimesh.load(path, force="mesh")
    return Mesh(np.asarray(loaded.vertices, dtype=float), np.asarray(loaded.faces, dtype=int))


def _primitive(geometry) -> Mesh | None:
    """A triangle mesh of a coal primitive (sphere, box, cylinder, capsule), or None."""
    import trimesh

    kind = type(geometry).__name__
    if kind == "Sphere":
        m = trimesh.creation.icosphere(subdivisions=2, radius=geometry.radius)
    elif kind == "Box":
        m = trimesh.creation.box(extents=2.0 * np.asarray(geometry.halfSide))
    elif kind == "Cylinder":
        m = trimesh.creation.cylinder(radius=geometry.radius, height=2.0 * geometry.halfLength)
    elif kind == "Capsule":
        m = trimesh.creation.capsule(radius=geometry.radius, height=2.0 * geometry.halfLength)
    else:
        return None
    return Mesh(np.asarray(m.vertices, dtype=float), np.asarray(m.faces, dtype=int))


def _bvh_mesh(geometry) -> Mesh | None:
    """The triangle mesh of a coal BVH model (a mesh Pinocchio loaded), or None."""
    if not hasattr(geometry, "num_tris"):
        return None
    faces = np.array([[t[0], t[1], t[2]] for t in map(geometry.tri_indices,
                                                       range(geometry.num_tris))], dtype=int)
    return Mesh(np.asarray(geometry.vertices(), dtype=float), faces.reshape(-1, 3))


def hand_meshes(hand, q) -> list[tuple[str, Mesh, tuple[float, ...]]]:
    """(name, mesh in the hand frame, RGB in [0, 1]) of every visual geometry of the hand at q.

    Mesh files are found as for the planner (:mod:`grasp_planner.robot.mesh_paths`: the
    ``--package-path`` folders, ``ROS_PACKAGE_PATH``, the URDF's folder and its parents).
    Empty when the hand has no visual geometry.
    """
    import pinocchio as pin

    geom = hand.geometry("visual")
    data = geom.createData()
    pin.forwardKinematics(hand.model, hand.data, np.asarray(q, dtype=float))
    pin.updateGeometryPlacements(hand.model, hand.data, geom, data)
    out = []
    for k, obj in enumerate(geom.geometryObjects):
        scale = np.asarray(obj.meshScale)
        mesh = None
        if obj.meshPath and Path(obj.meshPath).is_file():
            try:
                mesh = _load_mesh(obj.meshPath)
            except (ImportError, ValueError, OSError):
                # a format trimesh cannot read here (.dae needs pycollada: the Franka hand's
                # visuals): the triangles Pinocchio read (assimp), already scaled
                mesh, scale = _bvh_mesh(obj.geometry), np.ones(3)
        else:
            mesh = _primitive(obj.geometry)
        if mesh is None:
            continue
        placement = data.oMg[k]
        R, t = np.asarray(placement.rotation), np.asarray(placement.translation)
        V = (mesh.vertices * scale) @ R.T + t
        rgb = tuple(float(c) for c in np.asarray(obj.meshColor)[:3])
        out.append((obj.name, Mesh(V, mesh.faces), rgb))
    return out


def _rgb(rgb) -> str:
    r, g, b = (int(round(255 * min(max(c, 0.0), 1.0))) for c in rgb)
    return f"rgb({r},{g},{b})"


def _mesh_trace(go, mesh: Mesh, name: str, color: str, opacity: float, hover: str | None = None):
    V, F = mesh.vertices, mesh.faces
    return go.Mesh3d(x=V[:, 0], y=V[:, 1], z=V[:, 2], i=F[:, 0], j=F[:, 1], k=F[:, 2],
                     color=color, opacity=opacity, name=name, flatshading=False,
                     hoverinfo="text" if hover else "name", hovertext=hover,
                     showlegend=True, lighting=dict(ambient=0.55, diffuse=0.7, specular=0.2))


def _lines(go, segments, name: str, color: str, width: float, legend: bool = True):
    """One Scatter3d of disjoint segments (k, 2, 3), separated by None."""
    xs: list = []
    ys: list = []
    zs: list = []
    for a, b in segments:
        xs += [a[0], b[0], None]
        ys += [a[1], b[1], None]
        zs += [a[2], b[2], None]
    return go.Scatter3d(x=xs, y=ys, z=zs, mode="lines", line=dict(color=color, width=width),
                        name=name, hoverinfo="name", showlegend=legend)


def contact_hover(c) -> str:
    """Hover text of one contact report: α, f_n, ‖f_t‖, m_n, A, margin."""
    f = c.force
    lines = [f"<b>{html.escape(c.frame)}</b> ({c.model})", f"α = {c.alpha:.3f}",
             f"f_n = {f[2]:.3f} N", f"‖f_t‖ = {float(np.hypot(f[0], f[1])):.3f} N"]
    if len(f) == 4:
        lines.append(f"m_n = {f[3]:.4g} N·m")
    if c.A is not None:
        lines.append(f"A = {c.A:.4g} 1/m")
    lines += [f"μ_eff = {c.mu:.3g}", f"margin = {c.margin:.3f} N"]
    return "<br>".join(lines)


def figure(result: PlanResult):
    """The plotly Figure of the grasp (see the module docstring)."""
    require_viz()
    import plotly.graph_objects as go

    from grasp_planner.viz.plotting import title

    grasp, report = result.grasp, result.report
    traces = []
    P = np.array([c.position for c in grasp.contacts])
    points = [P]
    if grasp.hand is not None and grasp.q is not None:
        meshes = hand_meshes(grasp.hand, grasp.q)
        for k, (name, mesh, rgb) in enumerate(meshes):
            trace = _mesh_trace(go, mesh, "hand (URDF visual meshes)", _rgb(rgb), 1.0,
                                f"{report.robot}: {name}")
            trace.update(legendgroup="hand", showlegend=k == 0)
            traces.append(trace)
            points.append(mesh.vertices)
        if not meshes:
            sk = hand_skeleton(grasp.hand, grasp.q, [c.frame for c in grasp.contacts])
            traces.append(_lines(go, sk.segments, "hand (joint frames)", "rgb(60,60,60)", 6))
            points.append(sk.joint_origins)
    scene = getattr(grasp, "scene", None)
    shape = object_mesh(scene) if scene is not None else None
    if shape is not None:
        traces.append(_mesh_trace(go, shape, f"object: {report.object}", "rgb(120,160,220)",
                                  0.45))
        points.append(shape.vertices)
    size = scene_size(np.vstack(points))
    hovers = [contact_hover(c) for c in report.contacts]
    for c, rc, hover in zip(grasp.contacts, report.contacts, hovers, strict=True):
        cone = cone_mesh(c.position, c.rotation, rc.mu, 0.3 * size, n=32)
        traces.append(_mesh_trace(go, cone, f"cone {c.frame}", "rgb(255,150,40)", 0.3, hover))
    axis = 0.15 * size
    for k, (color, label) in enumerate((("red", "t1"), ("green", "t2"), ("blue", "n"))):
        segs = [(c.position, c.position + axis * c.rotation[:, k]) for c in grasp.contacts]
        traces.append(_lines(go, segs, f"contact frames: {label}", color, 5))
    if result.forces is not None:
        tails, heads = force_arrows(P, [c.rotation for c in grasp.contacts],
                                    [rc.force for rc in report.contacts], 0.45 * size)
        traces.append(_lines(go, list(zip(tails, heads, strict=True)), "contact forces",
                             "rgb(200,20,20)", 8))
        d = heads - tails
        traces.append(go.Cone(x=heads[:, 0], y=heads[:, 1], z=heads[:, 2], u=d[:, 0],
                              v=d[:, 1], w=d[:, 2], anchor="tip", sizemode="absolute",
                              sizeref=0.08 * size, colorscale=[[0, "rgb(200,20,20)"],
                                                              [1, "rgb(200,20,20)"]],
                              showscale=False, name="force heads", hoverinfo="skip"))
    if grasp.hand is not None and grasp.q is not None:
        pad_trace = _pads_trace(go, grasp.hand, grasp.q, [c.frame for c in grasp.contacts],
                                0.1 * size)
        if pad_trace is not None:
            traces.append(pad_trace)
    traces.append(go.Scatter3d(x=P[:, 0], y=P[:, 1], z=P[:, 2], mode="markers+text",
                               marker=dict(size=6, color=[c.alpha for c in report.contacts],
                                           colorscale="RdYlGn_r", cmin=0.0, cmax=1.0,
                                           colorbar=dict(title="α", len=0.45, x=0.0,
                                                         xanchor="left")),
                               text=[c.frame for c in report.contacts], textposition="top center",
                               hovertext=hovers, hoverinfo="text", name="contacts"))
    fig = go.Figure(traces)
    fig.update_layout(title=dict(text=title(report), x=0.5, font=dict(size=15)),
                      scene=dict(aspectmode="data", xaxis_title="x [m]", yaxis_title="y [m]",
                                 zaxis_title="z [m]"),
                      legend=dict(itemsizing="constant", font=dict(size=11)),
                      margin=dict(l=0, r=0, t=50, b=0), template="plotly_white")
    return fig


def _pads_trace(go, hand, q, frames: list[str], length: float):
    """The pads found from the collision geometry on the contacts' frames
    (:func:`grasp_planner.robot.pad_geometry.find_pads`): each its centre and a segment of
    ``length`` [m] along its normal, at q; None when no frame has a pad."""
    import pinocchio as pin

    from grasp_planner.robot.pad_geometry import find_pads

    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, np.asarray(q, dtype=float))
    xs: list[float | None] = []
    ys: list[float | None] = []
    zs: list[float | None] = []
    for frame, pad in find_pads(hand, list(dict.fromkeys(frames))).items():
        if pad is None:
            continue
        M = data.oMf[hand.frame_id(frame)]
        R, t = np.asarray(M.rotation), np.asarray(M.translation)
        a = R @ pad.point + t
        b = a + length * (R @ pad.normal)
        for x in (a, b):
            xs.append(float(x[0]))
            ys.append(float(x[1]))
            zs.append(float(x[2]))
        xs.append(None)
        ys.append(None)
        zs.append(None)
    if not xs:
        return None
    return go.Scatter3d(x=xs, y=ys, z=zs, mode="lines+markers", name="pads found (normal)",
                        line=dict(color="rgb(30,140,60)", width=4),
                        marker=dict(size=3, color="rgb(30,140,60)"), hoverinfo="skip")


def write_html(result: PlanResult, path: str | os.PathLike) -> None:
    """Write the page to ``path`` (files.write_output), with plotly.js inlined (offline)."""
    from grasp_planner.files import write_output

    fig = figure(result)
    page = fig.to_html(include_plotlyjs=True, full_html=True, default_height="96vh",
                       config={"displaylogo": False, "responsive": True})
    write_output(path, page, flag="--html")


__all__ = ["INSTALL_HINT", "contact_hover", "figure", "hand_meshes", "require_viz",
           "write_html"]
