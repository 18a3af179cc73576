"""Contact mechanics: pressure, friction, limit surfaces, contact models, the grasp, slip
measures, stiffness."""
