"""plan(): the status it reports is the one the forces earn, judged independently."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

import grasp_planner as gp

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def twisted():
    """The tri_hand ball twisted by 0.02 N·m about z: only friction (μ = 0.2) resists it."""
    data = yaml.safe_load((ROOT / "robots" / "tri_hand_sphere.yaml").read_text())
    data["robot"] = str(ROOT / "robots" / "tri_hand.urdf")
    data["external_wrench"] = [0, 0, 0, 0, 0, 0.02]
    for contact in data["contacts"]:
        contact["friction"] = {"mu": 0.2}
    return gp.load_scene(data)


def independent_alpha(report, scene) -> np.ndarray:
    forces = np.concatenate([c.force for c in report.contacts])
    return gp.slip.alpha(forces, gp.build_grasp(None, scene).contacts)


def test_a_grasp_that_slips_is_reported_slips(twisted):
    # min_force with α ≤ 1.5 allowed: the least squeeze leaves the contacts past the onset
    report = gp.plan(None, twisted, objective="min_force", alpha_target=1.5,
                     disturbances=False)
    alpha = independent_alpha(report, twisted)
    assert alpha.max() == pytest.approx(1.5, rel=1e-6)
    assert report.max_alpha == pytest.approx(alpha.max(), rel=1e-9)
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
