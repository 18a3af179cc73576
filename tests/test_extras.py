"""Optional extras: one install hint that a checkout can follow, exit 2 when one is missing."""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

import pytest

from grasp_planner.cli import command as cli
from grasp_planner.errors import EXTRAS, InputError, MissingExtraError, install_hint

ROOT = Path(__file__).resolve().parents[1]
SPHERE = ROOT / "robots" / "tri_hand_sphere.yaml"


def _name(requirement: str) -> str:
    """The package of a requirement, with its extras: ``dask[distributed]>=2024.1`` →
    ``dask[distributed]``."""
    match = re.match(r"[A-Za-z0-9_.-]+(\[[^\]]*\])?", requirement)
    assert match, requirement
    return match.group(0)


def test_the_extras_table_is_pyprojects():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]
    declared = {name: tuple(_name(r) for r in reqs) for name, reqs in extras.items()
                if name != "test"}
    assert EXTRAS == declared


@pytest.mark.parametrize("extra", sorted(EXTRAS))
def test_the_hint_is_the_checkout_command_and_the_packages(extra):
    hint = install_hint(extra)
    assert hint.startswith(f"pip install '.[{extra}]' ")
    assert "grasp-planner[" not in hint  # no index has the package
    assert all(p in hint for p in EXTRAS[extra])


def test_no_message_names_an_index_package():
    """Every install command of the package and the docs is a checkout's (or the packages')."""
    files = [*(ROOT / "grasp_planner").rglob("*.py"), *(ROOT / "docs").glob("*.md"),
             ROOT / "README.md"]
    offenders = [str(p.relative_to(ROOT)) for p in files
                 if re.search(r"pip install\s+'?grasp-planner\[", p.read_text())]
    assert offenders == []


def test_a_missing_cvxpy_is_exit_2_with_the_install_command(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "cvxpy", None)  # ``import cvxpy`` fails
    assert cli.main([str(SPHERE), "--backend", "cvxpy", "--no-disturbances"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("plan-grasp: error: --backend cvxpy needs cvxpy")
    assert "pip install '.[cvxpy]'" in err and "internal error" not in err


def test_a_missing_cvxpy_is_refused_by_the_optimizer_too(monkeypatch):
    import grasp_planner as gp

    grasp = gp.build_grasp(None, gp.load_scene(SPHERE))
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(MissingExtraError, match=r"pip install '\.\[cvxpy\]'") as info:
        gp.optimize_forces(grasp, backend="cvxpy")
    assert isinstance(info.value, ImportError) and isinstance(info.value, InputError)
    assert info.value.name == "cvxpy"


def test_a_missing_cvxpy_stops_a_search_before_it_runs(monkeypatch, capsys):
    """--backend applies to the re-plan after the search: refused before the search."""
    import grasp_planner.search.synthesis as synthesis

    def never(*args, **kwargs):
        raise AssertionError("the search ran")

    monkeypatch.setattr(synthesis, "search_grasps", never)
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    code = cli.main(["allegro_right_hand", str(ROOT / "robots" / "allegro_sphere.yaml"),
                     "--search", "3", "--backend", "cvxpy"])
    assert code == 2 and "pip install '.[cvxpy]'" in capsys.readouterr().err


def test_report_validation_without_jsonschema_says_how_to_install(monkeypatch):
    from grasp_planner.report.schema import schema, validate

    monkeypatch.setitem(sys.modules, "jsonschema", None)
    with pytest.raises(ImportError, match=r"grasp_planner.report.schema.validate needs jsonschema.*"
                                          r"pip install '\.\[schema\]'"):
        validate({})
    assert schema()["title"] == "grasp_planner report"  # the schema itself needs nothing


def _requirements() -> list[str]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    return [*project["dependencies"], *(r for name, reqs in
                                        project["optional-dependencies"].items()
                                        if name != "test" for r in reqs)]


def test_fast_moving_dependencies_have_upper_bounds():
    from packaging.requirements import Requirement

    bounded = {Requirement(r).name for r in _requirements()
               if any(s.operator in ("<", "<=", "~=", "==") for s in Requirement(r).specifier)}
    assert {"numpy", "pin", "mujoco", "clarabel", "example-robot-data", "pydantic"} <= bounded


def test_the_installed_versions_are_inside_the_declared_ranges():
    """The bounds were set from the versions tested: each installed one satisfies them."""
    from importlib.metadata import PackageNotFoundError, version

    from packaging.requirements import Requirement

    checked = 0
    for text in _requirements():
        req = Requirement(text)
        try:
            installed = version(req.name)
        except PackageNotFoundError:  # an extra not installed here
            continue
        assert req.specifier.contains(installed, prereleases=True), (text, installed)
        checked += 1
    assert checked >= 10
