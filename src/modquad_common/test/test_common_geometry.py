"""The shared geometry against closed forms and independent computations."""

import argparse
import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from modquad_common.cli_types import finite_float
from modquad_common.geometry import (
    module_forces,
    quaternion_multiply,
    quaternion_to_rotation,
    skew,
    vee,
    yaw_quaternion,
)
from modquad_common.rates import physics_substeps
from modquad_common.stamps import duration_ns, NS_PER_S, stamp_ns

finite = st.floats(-10.0, 10.0)


@given(st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=3, max_size=3))
def test_skew_is_the_cross_product_and_vee_inverts_it(v, w):
    np.testing.assert_allclose(skew(v) @ w, np.cross(v, w), atol=1e-12)
    np.testing.assert_array_equal(vee(skew(v)), v)


def test_skew_batches_over_leading_axes():
    vectors = np.arange(12.0).reshape(2, 2, 3)
    batched = skew(vectors)
    assert batched.shape == (2, 2, 3, 3)
    np.testing.assert_array_equal(batched[1, 0], skew(vectors[1, 0]))


def test_quaternion_to_rotation_closed_forms():
    # (w, x, y, z) order: a quarter turn about x maps y to z.
    half = math.sqrt(0.5)
    quarter_x = quaternion_to_rotation([half, half, 0.0, 0.0])
    np.testing.assert_allclose(quarter_x @ [0, 1, 0], [0, 0, 1], atol=1e-12)
    yaw = 0.7
    c, s = math.cos(yaw), math.sin(yaw)
    rz = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.testing.assert_allclose(quaternion_to_rotation(yaw_quaternion(yaw)), rz, atol=1e-12)
    # not normalised on input: the same rotation
    np.testing.assert_allclose(quaternion_to_rotation([2.0, 0, 0, 0]), np.eye(3), atol=1e-12)


@settings(max_examples=100)
@given(st.lists(finite, min_size=4, max_size=4), st.lists(finite, min_size=4, max_size=4))
def test_hamilton_product_composes_rotations(a, b):
    a, b = np.array(a), np.array(b)
    if np.linalg.norm(a) < 1e-3 or np.linalg.norm(b) < 1e-3:
        return
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    composed = quaternion_to_rotation(quaternion_multiply(a, b))
    expected = quaternion_to_rotation(a) @ quaternion_to_rotation(b)
    np.testing.assert_allclose(composed, expected, atol=1e-9)


@given(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(0.0, 100.0))
def test_module_force_is_the_thrust_axis_tilted_then_twisted(tilt, twist, thrust):
    # F = R_x(tilt) R_y(twist) [0, 0, T], computed independently with rotation matrices.
    ca, sa, cb, sb = math.cos(tilt), math.sin(tilt), math.cos(twist), math.sin(twist)
    r_x = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    r_y = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    expected = r_x @ r_y @ [0.0, 0.0, thrust]
    np.testing.assert_allclose(module_forces([tilt, twist, thrust]), expected, atol=1e-9)
    assert np.linalg.norm(module_forces([tilt, twist, thrust])) == pytest.approx(thrust, abs=1e-9)


def test_module_forces_batch_shape():
    assert module_forces(np.zeros((4, 5, 3))).shape == (4, 5, 3)


def test_physics_substeps():
    assert physics_substeps(100.0, 1000.0) == 10
    assert physics_substeps(100.0, 100.0) == 1
    assert physics_substeps(100.0, 150.0) is None  # not an integer multiple
    assert physics_substeps(100.0, 50.0) is None  # slower than control
    assert physics_substeps(3.0, 3.0e9) is None  # steps of a non-integer number of ns


def test_stamps():
    class Stamp:
        sec, nanosec = 3, 250

    assert stamp_ns(Stamp) == 3 * NS_PER_S + 250
    assert duration_ns(Stamp) == 3_000_000_250


def test_finite_float():
    assert finite_float("2.5") == 2.5
    for bad in ("nan", "inf", "x"):
        with pytest.raises(argparse.ArgumentTypeError):
            finite_float(bad)
