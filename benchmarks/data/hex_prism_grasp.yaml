# The best of 100 searched grasps of robots/search/allegro_hex_prism.yaml (a triangle-mesh object):
#   plan-grasp robots/search/allegro_hex_prism.yaml --search 100 --no-disturbances --write-best FILE
# (candidate 87, 2026-12-22); the mesh path made relative. Used by benchmarks/simulation.py --three-way.
robot: allegro_right_hand
configuration:
  joint_0.0: 0.2279178379712848
  joint_1.0: 0.4068103362160159
  joint_2.0: 0.6466740469367673
  joint_3.0: 1.0628780500937252
  joint_12.0: 1.111350827558873
  joint_13.0: 0.372565935514747
  joint_14.0: 0.751872711730992
  joint_15.0: 0.3838396214154048
  joint_4.0: -0.09399776779569194
  joint_5.0: 0.78922945378131
  joint_6.0: 0.38201801136654173
  joint_7.0: 0.8472929207310621
  joint_8.0: 0.17636911707815486
  joint_9.0: 0.3771778136084817
  joint_10.0: 0.9116236554218277
  joint_11.0: 0.8633054463588347
object:
  name: hex_prism
  mass: 0.15
  pose:
    position: [0.07749582323924728, 0.022463294453108424, 0.02595870441071886]
    quaternion: [0.5771661484049184, -0.441412059430162, 0.4295204559424214, 0.5362339124412681]
  shape:
    mesh:
      path: ../../robots/meshes/hex_prism.stl
      scale: 1.0
external_wrench: [0.3, 0.0, 0.0, 0.0, 0.0, 0.02]
contacts:
- frame: link_3.0_tip
  offset: [0.007872708345414429, 0.0009268337186285966, 0.009008964566810936]
  friction:
    mu: 0.8
- frame: link_7.0_tip
  offset: [0.011384570142942993, -0.00048630724358263584, -0.003762322145331262]
  friction:
    mu: 0.8
- frame: link_11.0_tip
  offset: [0.007872708347646216, -0.0008634748409044773, 0.009015257870522974]
  friction:
    mu: 0.8
- frame: link_15.0_tip
  offset: [0.007872708348119494, -0.004083964337560174, 0.008083421215981894]
  friction:
    mu: 0.8
limits:
  max_normal_force: 15.0
  min_normal_force: 0.5
  joint_torque: urdf
