"""Grasp analysis: building a grasp, closure, disturbances, stability, redistribution,
pinches, the planner and the report's assembly."""
