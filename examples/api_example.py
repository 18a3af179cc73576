"""Plan the forces of the Allegro hand holding a ball, then look at one finger closely."""

from pathlib import Path

import numpy as np

import grasp_planner as gp

scene = gp.load_scene(Path(__file__).resolve().parents[1] / "robots" / "allegro_sphere.yaml")
hand = gp.load_hand("allegro_right_hand")
grasp = gp.build_grasp(hand, scene)                 # G (6 × m), J (m × 16), w_ext (6,)
solution = gp.optimize_forces(grasp, model="linear", objective="min_alpha")
for contact, sl, a in zip(grasp.contacts, grasp.slices, solution.alpha, strict=True):
    print(f"{contact.frame:>14}  f = {np.round(solution.forces[sl], 4)}  alpha = {a:.3f}")
print("equilibrium residual:", np.abs(grasp.equilibrium_residual(solution.forces)).max())

# Which push on the object drives each finger toward slip fastest (δV per unit disturbance)?
# The pads' stiffness follows from the Hertz contact at the planned normal forces.
held = gp.mechanics.pad.at_forces(grasp, solution.forces)
S = gp.mechanics.stiffness.force_sensitivity(held, gp.mechanics.stiffness.contact_stiffness(held))
dV = gp.mechanics.slip.potential_change(solution.forces, S @ [0, 0, -1.0, 0, 0, 0], held.contacts)
print("δV for a 1 N downward push [N]:", np.round(dV, 4))
