"""Object geometry: contact frames, primitive shapes, triangle meshes, distance fields."""
