"""The public API: names in ``__all__``, no slow import on the default path, examples that run."""

from __future__ import annotations

import inspect
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import grasp_planner as gp

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", gp.__all__)
def test_every_public_name_is_what_it_says(name):
    """Each name of ``__all__`` is the package's own object under its own name."""
    obj = getattr(gp, name)
    if isinstance(obj, types.ModuleType):
        assert obj.__name__.startswith("grasp_planner.") and obj.__name__.endswith(f".{name}")
    else:
        assert obj.__name__ == name and obj.__module__.startswith("grasp_planner.")
        assert getattr(sys.modules[obj.__module__], name) is obj  # defined where it claims


def test_all_lists_every_public_name_once():
    assert len(set(gp.__all__)) == len(gp.__all__) and gp.__all__ == sorted(gp.__all__)
    public = {name for name, obj in vars(gp).items()
              if not name.startswith("_") and not isinstance(obj, types.ModuleType)}
    assert public == set(gp.__all__) - {n for n in gp.__all__
                                        if isinstance(getattr(gp, n), types.ModuleType)}
    assert "InfeasibleError" not in public  # removed: nothing raised it


def test_default_path_does_not_import_cvxpy():
    code = ("import sys, grasp_planner as gp; "
            "r = gp.plan(None, 'robots/tri_hand_sphere.yaml', disturbances=False); "
            "print(r.status, 'cvxpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, timeout=120, check=True)
    assert out.stdout.split() == ["holds", "False"]


def test_api_example_runs():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "api_example.py")],
                         capture_output=True, text=True, timeout=120, check=True)
    assert "link_15.0_tip" in out.stdout
    residual = float(out.stdout.split("equilibrium residual:")[1].split()[0])
    assert residual < 1e-6


def test_plan_matches_its_parts():
    """plan() reports what optimize_forces and slip give for the same grasp."""
    scene = gp.load_scene(ROOT / "robots" / "allegro_sphere.yaml")
    report = gp.plan("allegro_right_hand", scene, objective="max_margin", samples=500)
    grasp = gp.build_grasp("allegro_right_hand", scene)
    solution = gp.optimize_forces(grasp, objective="max_margin")
    forces = np.concatenate([c.force for c in report.contacts])
    assert np.allclose(forces, solution.forces, atol=1e-6)
    assert np.allclose([c.alpha for c in report.contacts],
                       gp.mechanics.slip.alpha(forces, grasp.contacts), rtol=1e-6)
    margin = gp.mechanics.slip.margin(forces, grasp.contacts).min()
    assert report.min_margin == pytest.approx(margin, rel=1e-6)
    tau = grasp.joint_torques(forces)
    assert np.allclose([report.joint_torques[j] for j in grasp.joint_names], tau)
    assert report.disturbances.samples == 500
    assert report.stiffness.after.alpha_max <= report.stiffness.before.alpha_max
    # the typed sections are what the JSON writes (one serialiser), keys as documented
    data = report.to_dict()
    assert data["disturbances"] == report.disturbances.to_dict()
    assert list(data["stiffness"]["after"]) == ["scale", "slip_fraction", "alpha_max", "alpha_p95"]
    assert data["solver"]["backend"] == report.solver.backend == "clarabel"
    # no dict-style access (that shim is gone): the sections are typed objects only
    with pytest.raises(TypeError):
        report.disturbances["samples"]  # type: ignore[index]
    assert not hasattr(report.disturbances, "get")


def test_readme_python_example_runs():
    """The README's API example runs as written, from the repository root."""
    import re

    block = re.search(r"### Python API\n\n```python\n(.*?)```",
                      (ROOT / "README.md").read_text(), re.S)
    assert block is not None
    out = subprocess.run([sys.executable, "-c", block.group(1)], cwd=ROOT, capture_output=True,
                         text=True, timeout=300, check=True)
    assert "slip_fraction" in out.stdout  # the last line prints the redistribution result


def test_every_parameter_of_the_public_api_is_annotated():
    """Each function and class the package exports (and each public method of those
    classes) annotates every parameter: the API reference shows the types."""
    missing = []
    for name in gp.__all__:
        obj = getattr(gp, name)
        if isinstance(obj, types.ModuleType):
            continue
        targets = [(name, obj)]
        if inspect.isclass(obj):
            targets = [(f"{name}.__init__", obj.__init__)] + [
                (f"{name}.{m}", f) for m, f in vars(obj).items()
                if inspect.isfunction(f) and not m.startswith("_")]
        for label, function in targets:
            try:
                parameters = inspect.signature(function).parameters.values()
            except (TypeError, ValueError):  # a builtin slot: nothing of ours
                continue
            missing += [f"{label}({p.name})" for p in parameters
                        if p.name not in ("self", "cls")
                        and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
                        and p.annotation is inspect.Parameter.empty]
    assert not missing, missing
