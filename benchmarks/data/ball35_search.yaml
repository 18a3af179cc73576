# Issue 24's case: the Allegro right hand's index, middle, ring and thumb (12 mm fingertip
# spheres, pads facing +x, soft Hertz pads E = 2 MPa, mu 0.8) on a ball of radius 35 mm,
# 0.08 kg, gravity only. No configuration and no pose: the grasps are searched for,
#   plan-grasp benchmarks/data/ball35_search.yaml --search 200 --top 10
# benchmarks/ball_pushes.py takes the 10 best and pushes them with 10 m g along +-x/y/z in
# MuJoCo (matched mu_spin and 0.02 m) and Drake (docs/drake.md).
robot: allegro_right_hand
configuration: auto
object:
  name: ball35
  mass: 0.08
  shape:
    sphere:
      radius: 0.035
gravity: [0.0, 0.0, -9.81]
contacts:
- {frame: link_3.0_tip, offset: [0.012, 0.0, 0.0], model: soft, friction: {mu: 0.8},
   patch: {fingertip_radius: 0.012, modulus: 2000000.0, poisson: 0.5}}
- {frame: link_7.0_tip, offset: [0.012, 0.0, 0.0], model: soft, friction: {mu: 0.8},
   patch: {fingertip_radius: 0.012, modulus: 2000000.0, poisson: 0.5}}
- {frame: link_11.0_tip, offset: [0.012, 0.0, 0.0], model: soft, friction: {mu: 0.8},
   patch: {fingertip_radius: 0.012, modulus: 2000000.0, poisson: 0.5}}
- {frame: link_15.0_tip, offset: [0.012, 0.0, 0.0], model: soft, friction: {mu: 0.8},
   patch: {fingertip_radius: 0.012, modulus: 2000000.0, poisson: 0.5}}
limits:
  max_normal_force: 15.0
  min_normal_force: 0.5
  joint_torque: urdf
stiffness:
  joint:
    joint_12.0: 4.0
    joint_13.0: 4.0
    joint_14.0: 4.0
    joint_15.0: 4.0
disturbances:
  force: 1.0
  torque: 0.05
  samples: 10000
  seed: 0
