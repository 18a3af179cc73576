"""Smoke tests of benchmark scripts: their counting, and one row against the docs it feeds."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_benchmark",
                                                  ROOT / "benchmarks" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_verdict_agreement_counts_each_grasp_in_one_cell():
    """The 2 × 2 tables of benchmarks/verdict_agreement.py: None (not evaluated) is not True."""
    bench = _load("verdict_agreement")
    rows = [{"stable": True, "sim_holds": True}, {"stable": True, "sim_holds": False},
            {"stable": False, "sim_holds": False}, {"stable": None, "sim_holds": True},
            {"stable": False, "sim_holds": False}]
    assert bench.agreement(rows, "stable", "sim_holds") == {
        "both": 1, "planner_only": 1, "simulator_only": 1, "neither": 2}


def test_verdict_agreement_row_is_the_docs_row():
    """One shipped example through the benchmark's re-plan and ``--simulate`` hand-off: its
    levels follow the gates, and its row is docs/report.md's ("Levels of the verdict"), the
    MuJoCo lost fraction within two of the 32 disturbances (it moves by that much when the
    planned forces change in the solver's last digits; the note under the table)."""
    pytest.importorskip("mujoco")
    from grasp_planner.report.document import ROBUST_SLIP_FRACTION, SIMULATED_LOST_FRACTION
    from grasp_planner.sim.handoff import CLI_SAMPLES
    from grasp_planner.sim.verify import AXES

    bench = _load("verdict_agreement")
    name = "tri_hand_sphere"
    row = bench.evaluate(name, str(ROOT / "robots" / f"{name}.yaml"))
    assert row["sim_disturbances"] == len(AXES) + CLI_SAMPLES
    assert row["robust"] == (row["stable"] is True
                             and row["slip_fraction"] <= ROBUST_SLIP_FRACTION)
    assert row["simulated"] == (row["sim_holds"] and row["sim_lost"] <= SIMULATED_LOST_FRACTION)
    docs = (ROOT / "docs" / "report.md").read_text(encoding="utf-8")
    documented = re.search(rf"^\| {name} \|.*\|$", docs, re.M)
    assert documented is not None
    got = bench.table([row]).splitlines()[-1].split(" | ")
    want = documented.group(0).split(" | ")
    assert got[:-1] == want[:-1]  # grasp, max α, stable (λ_min), slip fraction, hold
    lost = float(want[-1].rstrip(" |"))
    assert abs(row["sim_lost"] - lost) <= 2 / row["sim_disturbances"] + 0.005


def test_hydroelastic_limit_fit_recovers_a_line_and_the_intercepts():
    """benchmarks/hydroelastic_limit.py's A fit: onsets on f_t + A m_n = f_s give A back, and
    the two intercepts give f_s / m_s; a ray that held (None) is left out."""
    bench = _load("hydroelastic_limit")
    f_s, A = 2.4, 750.0
    rows = [{"f_t": f_s - A * m, "m_n": m, "f_max": 2.4} for m in (0.0, 1e-3, 2e-3, f_s / A)]
    rows[-1]["f_t"] = 0.0
    rows.append({"f_t": None, "m_n": None, "f_max": 2.4})
    got = bench.fit(rows)
    assert got["A_fit"] == pytest.approx(A, rel=1e-12)
    assert got["A_intercepts"] == pytest.approx(A, rel=1e-12)
    assert got["f_shear"] == f_s
    # a bulge (the interior onsets outside the line): the fitted A falls
    bent = [dict(r, f_t=1.1 * r["f_t"]) if r["f_t"] and r["m_n"] else r for r in rows]
    assert bench.fit(bent)["A_fit"] < A


def test_hydroelastic_limit_tables_and_figure_from_onsets_on_the_exact_curve(tmp_path):
    """Onsets placed on the planner's exact Hertz curve (Drake's patch = the planner's): every
    α exact is 1, α linear ≥ 1, and the tables and the figure are written."""
    from grasp_planner.mechanics.limit_surface import get_surface

    bench = _load("hydroelastic_limit")
    contact = bench.PADS["soft"]
    f_n = 3.0
    f_max, m_max = float(contact.max_shear(f_n)), float(contact.max_torsion(f_n))
    a = float(contact.patch_radius(f_n))
    x, y = get_surface("exact", "hertz").boundary(6)
    x[-1], y[0] = 0.0, 0.0
    rows = [{"pad": "soft", "f_n": f_n, "mu": 0.8, "modulus_h": 2.5e7, "a_planner": a,
             "a_drake": a, "depth": 2e-4, "faces": 100, "f_max": f_max, "m_max": m_max,
             "phi_deg": 0.0, "f_t": f_max * xi, "m_n": m_max * yi}
            for xi, yi in zip(x, y, strict=True)]
    (summ,) = bench.summary(rows)
    assert summ["alpha_exact"] == pytest.approx([1.0, 1.0], abs=1e-6)
    assert summ["alpha_linear"][0] == pytest.approx(1.0, abs=1e-9)
    assert summ["alpha_linear"][1] > 1.3
    assert summ["A_intercepts"] == pytest.approx(summ["linear_A"], rel=1e-9)
    lines = bench.tables(rows, [summ]).splitlines()
    # one row in the patch table, one per onset, one in the fit table
    assert sum(line.startswith("| soft | 3 |") for line in lines) == 1 + len(rows) + 1
    bench.figure(rows, [summ], tmp_path / "fig.png")
    assert (tmp_path / "fig.png").stat().st_size > 10_000


def test_standard_set_objects_are_the_issues():
    """benchmarks/synthesis.py --set standard: the eight objects, the three everyday ones
    closed, non-convex meshes of at least 20 000 triangles, every one a search form of the
    Allegro hand's four pads (no configuration: the grasp is searched for)."""
    pytest.importorskip("trimesh")
    bench = _load("synthesis")
    assert set(bench.STANDARD) == {"ball", "cube", "box", "cylinder", "hex_prism", "mug",
                                   "banana", "bottle"}
    for name in ("mug", "banana", "bottle"):
        scene = bench.standard_scene(name)
        shape = scene.object.shape
        assert shape.kind == "mesh" and len(shape.mesh.faces) >= 20_000
        assert not shape.convex and shape.mesh.is_watertight
        assert scene.object.mass == bench.STANDARD[name][1]
        assert len(scene.spec.contacts) == 4 and scene.spec.configuration == "auto"
    cube = bench.standard_scene("cube").object.shape
    assert cube.size == (0.05, 0.05, 0.05)
