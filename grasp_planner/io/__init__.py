"""Object files, their schema, the bundled examples and reference grasps."""
