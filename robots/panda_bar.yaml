# The Franka hand (example-robot-data's panda, its arm locked at the "ready" pose) pinches
# an aluminium bar of 20 x 20 x 200 mm, 0.2 kg, 30 mm off its centre of mass.
# Written by hand (not by generate_examples.py); tests/analysis/test_gripper.py checks it.
#
# At the ready pose the hand points down: panda_hand's axes are the base's x, -y, -z, the
# jaws close along the base's y, and the rubber tips (the last <collision> box of each
# finger, 17.5 x 15.2 x 18.5 mm) face each other with their inner faces 0.02 mm inside
# the finger frames' y = 0. panda_finger_joint1 = 10.02 mm puts those faces on the bar's
# sides (y = -10 mm and +10 mm); the pads' centres sit 45.25 mm along the finger frames'
# z, 486.63 mm above the base. The bar lies along the base's x, horizontal, its centre
# 30 mm beyond the pinch: gravity turns it about the pinch axis with m g d = 0.059 N·m.
#
# Pads: the tips' 17.5 x 18.5 mm rubber faces as flat rectangular pads (very_soft, size;
# uniform pressure), mu = 0.6; the pads press with at most 20 N (a gentle grasp; the Franka
# hand holds 70 N continuously). The report's gripper section says how far off its centre
# the bar may be pinched at 20 N before it turns between the pads, and the grip force that
# holds twice its weight where it is pinched.
robot: panda
locked_joints:
  panda_joint1: 0.0
  panda_joint2: -0.7853981633974483
  panda_joint3: 0.0
  panda_joint4: -2.356194490192345
  panda_joint5: 0.0
  panda_joint6: 1.5707963267948966
  panda_joint7: 0.7853981633974483
configuration:
  panda_finger_joint1: 0.01002
object:
  name: bar
  mass: 0.2
  com: [0.0, 0.0, 0.0]
  pose:
    position: [0.3368906, 0.0, 0.4866321]
    rpy: [0.0, 0.0, 0.0]
  shape:
    box: {size: [0.2, 0.02, 0.02]}
gravity: [0.0, 0.0, -9.81]
limits:
  max_normal_force: 20.0
gripper:
  safety_factor: 2.0
contacts:
  - frame: panda_leftfinger
    offset: [0.0, -0.00002, 0.04525]
    model: very_soft
    friction: {mu: 0.6}
    patch: {size: [0.0175, 0.0185]}
  - frame: panda_rightfinger
    offset: [0.0, 0.00002, 0.04525]
    model: very_soft
    friction: {mu: 0.6}
    patch: {size: [0.0175, 0.0185]}
