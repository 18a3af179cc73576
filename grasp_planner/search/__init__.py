"""Grasp search: starts, placement, candidates and their ranking."""
