"""shapes: signed distances and outward normals against closed forms and gradients."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from grasp_planner.errors import InputError
from grasp_planner.geometry.shapes import Box, Cylinder, Sphere


def test_sphere_closed_form():
    s = Sphere(0.03)
    pts = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.04, 0.0], [0.01, 0.02, -0.02]])
    np.testing.assert_allclose(s.signed_distance(pts), [-0.03, 0.0, 0.01, 0.0], atol=1e-15)
    np.testing.assert_allclose(s.outward_normal(pts[3]), [1 / 3, 2 / 3, -2 / 3])


def test_box_closed_form():
    b = Box((0.04, 0.06, 0.08))
    pts = np.array([[0, 0, 0], [0.02, 0, 0], [0.03, 0, 0], [0.03, 0.04, 0], [0.0, -0.02, 0.0],
                    [0.03, 0.04, 0.05]])
    expected = [-0.02, 0.0, 0.01, math.hypot(0.01, 0.01), -0.01, math.sqrt(3) * 0.01]
    np.testing.assert_allclose(b.signed_distance(pts), expected, atol=1e-15)
    np.testing.assert_array_equal(b.outward_normal([[0.02, 0.01, 0.03], [0.0, -0.03, 0.01],
                                                    [0.005, 0.01, -0.04]]),
                                  [[1, 0, 0], [0, -1, 0], [0, 0, -1]])


def test_cylinder_closed_form():
    c = Cylinder(0.02, 0.10)  # axis z, caps at ±0.05
    pts = np.array([[0, 0, 0], [0.02, 0, 0], [0, 0.03, 0.01], [0.0, 0.0, 0.06], [0.03, 0, 0.06],
                    [0.01, 0, 0.0]])
    expected = [-0.02, 0.0, 0.01, 0.01, math.hypot(0.01, 0.01), -0.01]
    np.testing.assert_allclose(c.signed_distance(pts), expected, atol=1e-15)
    np.testing.assert_allclose(c.outward_normal([[0.0, -0.02, 0.03], [0.006, 0.008, -0.05]]),
                               [[0, -1, 0], [0, 0, -1]], atol=1e-15)
    side = c.outward_normal([0.012, 0.016, 0.0])
    np.testing.assert_allclose(side, [0.6, 0.8, 0.0])


def _surface_point(shape, u, v, w):
    """A point on the shape's surface away from edges, from three numbers in [0, 1]."""
    if isinstance(shape, Sphere):
        d = np.array([u - 0.5, v - 0.5, w - 0.5]) + 1e-3
        return shape.radius * d / np.linalg.norm(d)
    if isinstance(shape, Box):
        half = np.asarray(shape.size) / 2
        face = int(w * 6) % 6
        axis, sign = face // 2, (-1) ** face
        p = np.empty(3)
        others = [k for k in range(3) if k != axis]
        p[axis] = sign * half[axis]
        p[others] = (np.array([u, v]) * 1.6 - 0.8) * half[others]
        return p
    angle = 2 * math.pi * u
    return np.array([shape.radius * math.cos(angle), shape.radius * math.sin(angle),
                     (v - 0.5) * 0.8 * shape.length])


@settings(max_examples=60, deadline=None)
@given(shape=st.sampled_from([Sphere(0.03), Box((0.04, 0.06, 0.08)), Cylinder(0.02, 0.1)]),
       u=st.floats(0, 1), v=st.floats(0, 1), w=st.floats(0, 1))
def test_outward_normal_is_the_gradient_of_the_signed_distance(shape, u, v, w):
    p = _surface_point(shape, u, v, w)
    assert abs(float(shape.signed_distance(p))) < 1e-12
    h = 1e-7
    grad = np.array([(shape.signed_distance(p + h * e) - shape.signed_distance(p - h * e)) / (2 * h)
                     for e in np.eye(3)])
    np.testing.assert_allclose(shape.outward_normal(p), grad, atol=1e-6)
    # stepping along the outward normal leaves the solid at unit rate
    assert float(shape.signed_distance(p + 1e-4 * shape.outward_normal(p))) == pytest.approx(1e-4)


def test_shape_errors():
    with pytest.raises(InputError, match="radius: must be > 0"):
        Sphere(0.0)
    with pytest.raises(InputError, match="size: must be 3 lengths > 0"):
        Box((0.1, -0.1, 0.1))
    with pytest.raises(InputError, match="length: must be > 0"):
        Cylinder(0.1, 0.0)
