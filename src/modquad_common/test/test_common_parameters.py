"""The parameter range check rclpy does not do: arrays element-wise, NaN/inf refused (issue 16,
the shared descriptor helper of modquad_common.ros.parameters).
"""

from __future__ import annotations

import math

import pytest

pytest.importorskip("rcl_interfaces")

from modquad_common.limits import (  # noqa: E402
    MAX_MODULE_INERTIA,
    MAX_QUOTED_CHARS,
    MIN_MODULE_INERTIA,
)
from modquad_common.ros.parameters import (  # noqa: E402
    describe,
    float_array_descriptor,
    float_descriptor,
    range_violation,
)

INERTIA = float_array_descriptor("kg m^2", MIN_MODULE_INERTIA, MAX_MODULE_INERTIA, length=3)


def test_an_array_descriptor_documents_its_element_range():
    (span,) = INERTIA.floating_point_range
    assert (span.from_value, span.to_value) == (MIN_MODULE_INERTIA, MAX_MODULE_INERTIA)
    assert "3 elements" in INERTIA.additional_constraints and INERTIA.read_only


@pytest.mark.parametrize(
    "value, reason",
    [
        ([1e308, 1e308, 1e308], "inertia[0] must be finite and in"),
        ([0.05, 0.05, MAX_MODULE_INERTIA * 2], "inertia[2]"),
        ([0.05, math.nan, 0.05], "inertia[1]"),
        ([0.05, 0.05, -math.inf], "inertia[2]"),
        ([0.05, 0.05], "must have 3 elements"),
        ([0.05, True, 0.05], "must be a number"),
        ([0.05, "x" * 10_000, 0.05], "must be a number"),
    ],
)
def test_arrays_are_checked_element_wise(value, reason):
    message = range_violation("inertia", value, INERTIA, length=3)
    assert message is not None and reason in message
    assert len(message) < 4 * MAX_QUOTED_CHARS + 100


def test_in_range_values_and_unranged_parameters_pass():
    assert (
        range_violation("inertia", [MIN_MODULE_INERTIA, 0.05, MAX_MODULE_INERTIA], INERTIA, 3)
        is None
    )
    assert range_violation("rate", 50.0, float_descriptor("Hz", 1.0, 100.0)) is None
    assert "rate must be finite" in range_violation(
        "rate", math.nan, float_descriptor("Hz", 1.0, 100.0)
    )
    assert range_violation("seed", 7, describe("seed", int_range=(0, 10))) is None
    assert "seed must be finite and in [0, 10]" in range_violation(
        "seed", 11, describe("seed", int_range=(0, 10))
    )
    assert range_violation("frames", ["a", "b"], describe("frames")) is None
