"""Robot hands from URDF or MJCF: kinematics, mesh paths, collision geometry, fingertips, pads."""
