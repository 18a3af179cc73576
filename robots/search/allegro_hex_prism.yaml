# Allegro right hand, index, middle, ring and thumb on a hexagonal prism (a triangle mesh,
# robots/meshes/hex_prism.stl, written by robots/make_mesh.py): 60 mm across the corners,
# 140 mm long, 0.15 kg. No configuration and no pose: the grasp is to be searched for,
#   plan-grasp robots/search/allegro_hex_prism.yaml --search 200 --write-best best.yaml
# Each contact's offset is the fingertip pad: from the 12 mm fingertip sphere's centre
# (the tip frame) to the middle of its pad (the frame's +x).
robot: allegro_right_hand
configuration: auto
object:
  name: hex_prism
  mass: 0.15
  shape:
    mesh:
      path: ../meshes/hex_prism.stl
      scale: 1.0
contacts:
- {frame: link_3.0_tip, offset: [0.012, 0.0, 0.0], friction: {mu: 0.8}}
- {frame: link_7.0_tip, offset: [0.012, 0.0, 0.0], friction: {mu: 0.8}}
- {frame: link_11.0_tip, offset: [0.012, 0.0, 0.0], friction: {mu: 0.8}}
- {frame: link_15.0_tip, offset: [0.012, 0.0, 0.0], friction: {mu: 0.8}}
external_wrench: [0.3, 0.0, 0.0, 0.0, 0.0, 0.02]
limits:
  max_normal_force: 15.0
  min_normal_force: 0.5
  joint_torque: urdf
