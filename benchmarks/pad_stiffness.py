"""Which part of the pad stiffness moves the slip fraction of the bundled examples.

For each Allegro example and force objective (linear model): the nominal forces, then the
slip fraction of random disturbances (compliant δf = −K Gᵀ K_g⁻¹ δw, linear model) with
the pads replaced by

- the former constant defaults (2000 N/m, 1000 N/m, 0.05 N·m/rad);
- the contact-mechanics pads at the planned forces (grasp_planner.mechanics.pad);
- the contact-mechanics normal/tangential with the default torsion, and the reverse;
- 8 × the defaults (the same ratios, stiffer) and 1000 × the contact-mechanics pads
  (the joints alone);

with the patch moment |m_n| each contact takes under a pure 0.05 N·m yaw (z) torque, and
the joint side's own stiffness at each contact (1 / diag(J K_θ⁻¹ Jᵀ)).

    python benchmarks/pad_stiffness.py [--samples N]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import grasp_planner as gp  # noqa: E402
from grasp_planner.mechanics.grasp import PadStiffness  # noqa: E402
from grasp_planner.mechanics.pad import at_forces  # noqa: E402


def with_pads(grasp, pads):
    out = at_forces(grasp, np.zeros(grasp.m))  # a copy; its pads are replaced below
    out.contacts = tuple(dataclasses.replace(c, pad=p) for c, p in zip(grasp.contacts, pads,
                                                                        strict=True))
    return out


def run(path: Path, objective: str, wrenches) -> None:
    scene = gp.load_scene(path)
    grasp = gp.build_grasp(gp.load_hand(scene.robot or "allegro_right_hand"), scene)
    forces = gp.optimize_forces(grasp, objective=objective).forces
    model_pads = [c.pad for c in at_forces(grasp, forces).contacts]
    old = PadStiffness()
    variants = {
        "constant defaults": [old] * len(model_pads),
        "contact mechanics": model_pads,
        "mechanics n, t + default torsion": [
            PadStiffness(p.normal, p.tangential, old.torsional) for p in model_pads],
        "default n, t + mechanics torsion": [
            PadStiffness(old.normal, old.tangential, p.torsional) for p in model_pads],
        "8 x defaults": [PadStiffness(8 * old.normal, 8 * old.tangential, 8 * old.torsional)]
        * len(model_pads),
        "1000 x mechanics (joints only)": [
            PadStiffness(1e3 * p.normal, 1e3 * p.tangential, 1e3 * p.torsional)  # type: ignore[operator]
            for p in model_pads],
    }
    k = grasp.joint_stiffness
    joint_side = np.diag((grasp.J / k) @ grasp.J.T)
    print(f"\n== {path.name} / {objective}: f_n = {np.round(forces[grasp.normal_index], 2)} N")
    for c, sl in zip(grasp.contacts, grasp.slices, strict=True):
        kj = 1.0 / joint_side[sl]
        print(f"  joint side at {c.frame}: t {kj[0]:.0f}, {kj[1]:.0f}, n {kj[2]:.0f} N/m"
              + (f", θ {kj[3]:.3g} N·m/rad" if len(kj) == 4 else ""))
    yaw = np.array([0, 0, 0, 0, 0, 0.05])
    for name, pads in variants.items():
        g = with_pads(grasp, pads)
        S = gp.mechanics.stiffness.force_sensitivity(g)
        st = gp.analysis.disturbances.evaluate_disturbances(g, forces, S, wrenches)
        df = S @ yaw
        m_n = [abs(df[sl][3]) * 1e3 if sl.stop - sl.start == 4 else 0.0 for sl in g.slices]
        print(f"  {name:34} slip {st.slip_fraction:.4f}  α p95 {st.alpha_p95:.3f}  "
              f"α max {st.alpha_max:.3f}  |m_n| under a 0.05 N·m yaw: "
              + ", ".join(f"{x:.2f}" for x in m_n) + " mN·m")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=20_000)
    args = parser.parse_args(argv)
    wrenches = gp.analysis.disturbances.sample_wrenches(1.0, 0.05, args.samples, 0)
    for name in ("allegro_sphere.yaml", "allegro_box.yaml"):
        for objective in ("min_alpha", "max_margin"):
            run(ROOT / "robots" / name, objective, wrenches)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
