"""plan(): the status it reports is the one the forces earn, judged independently."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.optimize import linprog

import grasp_planner as gp

ROOT = Path(__file__).resolve().parents[2]


def twisted_ball(mu: float):
    """The tri_hand ball twisted by 0.02 N·m about z: only friction (μ) resists the twist."""
    data = yaml.safe_load((ROOT / "robots" / "tri_hand_sphere.yaml").read_text())
    data["robot"] = str(ROOT / "robots" / "tri_hand.urdf")
    data["external_wrench"] = [0, 0, 0, 0, 0, 0.02]
    for contact in data["contacts"]:
        contact["friction"] = {"mu": mu}
    return gp.load_scene(data)


@pytest.fixture(scope="module")
def twisted():
    return twisted_ball(0.2)


def independent_alpha(report, scene) -> np.ndarray:
    forces = np.concatenate([c.force for c in report.contacts])
    return gp.mechanics.slip.alpha(forces, gp.build_grasp(None, scene).contacts)


def holdable_outer(grasp, mu: float) -> bool:
    """LP with the friction circle relaxed to its circumscribed octagon and no torque limits:
    if even this has no solution, no forces hold the grasp (point contacts)."""
    rows = []
    for sl in grasp.slices:
        for k in range(8):
            row = np.zeros(grasp.m)
            row[sl.start:sl.start + 3] = [np.cos(k * np.pi / 4), np.sin(k * np.pi / 4), -mu]
            rows.append(row)
    bounds = [(None, None), (None, None), (grasp.limits.min_normal, grasp.limits.max_normal)] \
        * len(grasp.contacts)
    res = linprog(np.zeros(grasp.m), A_ub=np.array(rows), b_ub=np.zeros(len(rows)),
                  A_eq=grasp.G, b_eq=-grasp.w_ext, bounds=bounds, method="highs")
    return res.status == 0


def test_a_grasp_that_slips_is_reported_slips():
    scene = twisted_ball(0.05)
    grasp = gp.build_grasp(None, scene)
    assert not holdable_outer(grasp, 0.05) and holdable_outer(grasp, 0.2)  # the LP can tell
    report = gp.plan(None, scene, disturbances=False)
    alpha = independent_alpha(report, scene)
    assert alpha.max() > 1.5  # the best forces found, judged here, slip
    assert report.max_alpha == pytest.approx(alpha.max(), rel=1e-6)
    assert report.status == "slips" and not report.holds and report.exit_code == 1


def test_a_grasp_that_holds_is_reported_holds(twisted):
    report = gp.plan(None, twisted, objective="min_force", disturbances=False)
    assert independent_alpha(report, twisted).max() <= 1.0 + 1e-6
    assert report.status == "holds" and report.exit_code == 0
    # min α of this grasp is 0.97: holding, but barely
    best = gp.plan(None, twisted, disturbances=False)
    assert 0.9 < independent_alpha(best, twisted).max() < 1.0 and best.status == "holds"


def test_robot_and_scene_are_resolved_once_with_one_message(twisted, tmp_path):
    data = yaml.safe_load((ROOT / "robots" / "tri_hand_sphere.yaml").read_text())
    del data["robot"]
    path = tmp_path / "nameless.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(gp.InputError, match=r"nameless\.yaml: robot: no robot given"):
        gp.plan(None, path)
    with pytest.raises(gp.InputError, match=r"nameless\.yaml: robot: no robot given"):
        gp.build_grasp(None, path)
    with pytest.raises(gp.InputError, match="no object file given"):
        gp.plan("allegro_right_hand", None)


def test_the_worst_contact_is_an_index_and_a_frame_that_agree():
    """ForceSolution.worst_contact is the index of the largest α, worst_frame its frame: the
    report's worst_contact (a frame name) is worst_frame."""
    grasp = gp.build_grasp(None, gp.load_scene(ROOT / "robots" / "allegro_box.yaml"))
    sol = gp.optimize_forces(grasp, objective="max_margin")
    i = int(np.argmax(sol.alpha))
    assert np.ptp(sol.alpha) > 1e-3  # the contacts differ: the worst one is well defined
    assert sol.worst_contact == i and sol.worst_frame == grasp.contacts[i].frame
    data = sol.to_dict()
    assert data["worst_contact"] == i and data["worst_frame"] == grasp.contacts[i].frame
    report = gp.plan(None, ROOT / "robots" / "allegro_box.yaml", objective="max_margin",
                     disturbances=False)
    assert report.worst_contact == sol.worst_frame
    empty = gp.ForceSolution(grasp, None, "infeasible", "no forces", "linear", "min_alpha",
                             "clarabel")
    assert empty.worst_contact is None and empty.worst_frame is None

def test_the_force_options_reach_the_solver_and_keywords_replace_them():
    """plan(robot, scene, options): the options object decides the solve (the soft-contact
    method the report shows); a keyword replaces its field, the others stay."""
    from grasp_planner.optimize import ForceOptions

    sphere = ROOT / "robots" / "allegro_sphere.yaml"
    options = ForceOptions(objective="max_margin", soft="conservative")
    report = gp.plan(None, sphere, options, disturbances=False)
    assert report.objective == "max_margin" and report.solver.soft_contacts == "conservative"
    refined = gp.plan(None, sphere, options, soft="refine", disturbances=False)
    assert refined.objective == "max_margin" and refined.solver.soft_contacts == "refine"
    assert refined.min_margin > report.min_margin  # refinement gains on the frozen A


def test_analyse_grasp_is_the_force_analysis_of_plan():
    """analyse_grasp(grasp, options) on the built grasp gives plan's forces and verdict."""
    from grasp_planner.analysis.planner import analyse_grasp
    from grasp_planner.optimize import ForceOptions

    sphere = ROOT / "robots" / "allegro_sphere.yaml"
    options = ForceOptions(objective="max_margin")
    whole = gp.analyse(None, sphere, options, disturbances=False)
    part = analyse_grasp(gp.build_grasp(None, sphere), options, compliance=False)
    assert np.array_equal(part.forces, whole.forces)
    assert part.report.status == whole.report.status == "holds"
    assert part.report.stability == whole.report.stability
    with pytest.raises(gp.InputError, match="vertices"):
        analyse_grasp(gp.build_grasp(None, sphere), ForceOptions(objective="robust"))
