"""controller_node's parameters: ``allocation`` described from the allocator table; every value
checked against its range (arrays element-wise, issue 16 item 6); loop frequencies below the module
angle bandwidth (item 7); every dynamic parameter flight-locked or harmless.
"""

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rcl_interfaces.msg")

from modquad_ctrl.allocators import (  # noqa: E402
    ALLOCATION_METHODS,
    ALLOCATORS,
    DEFAULT_ALLOCATION,
)
from modquad_ctrl.controller_node import (  # noqa: E402
    ARRAY_LENGTHS,
    check_parameters,
    PARAMETERS,
)
from modquad_ctrl.flight_safety import FLIGHT_LOCKED, frequency_limit  # noqa: E402


def test_allocation_parameter_offers_and_describes_every_method_of_the_table():
    default, descriptor = PARAMETERS["allocation"]
    assert default == DEFAULT_ALLOCATION
    assert descriptor.additional_constraints == "one of: " + ", ".join(ALLOCATION_METHODS)
    assert descriptor.read_only
    for name, cls in ALLOCATORS.items():
        bound = "|F_i| <= available max thrust" if cls.bounded else "W F = u"
        assert f"{name} ({bound}" in descriptor.description


DEFAULTS = {name: default for name, (default, _) in PARAMETERS.items()}


def _with(**changes):
    return check_parameters({**DEFAULTS, **changes})


def test_the_defaults_are_accepted():
    assert check_parameters(DEFAULTS) is None


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ([1e308] * 3, "nominal_inertia[0] must be finite and in [1e-06, 100000], got 1e+308"),
        ([0.05, float("nan"), 0.1], "nominal_inertia[1] must be finite and in"),
        ([0.05, 0.05, 0.0], "nominal_inertia[2] must be finite and in"),
        ([0.05, 0.05], "nominal_inertia must have 3 elements, got 2"),
        ([0.05, 0.05, 0.1, 0.1], "nominal_inertia must have 3 elements, got 4"),
    ],
)
def test_item_6_nominal_inertia_is_checked_element_wise(value, message):
    # rclpy applies floating_point_range to single doubles only: [1e308]*3 was accepted
    reason = _with(nominal_inertia=value)
    assert reason is not None and reason.startswith(message)
    _, descriptor = PARAMETERS["nominal_inertia"]
    assert descriptor.additional_constraints == "3 elements, each finite and in [1e-06, 100000]"


def test_every_array_parameter_is_checked_element_wise():
    assert set(ARRAY_LENGTHS) == {n for n, (d, _) in PARAMETERS.items() if isinstance(d, list)}
    for name, length in ARRAY_LENGTHS.items():
        (bounds,) = PARAMETERS[name][1].floating_point_range
        reason = _with(**{name: [bounds.to_value * 2] * length})
        assert reason is not None and reason.startswith(f"{name}[0] must be finite and in")


def test_loops_above_the_module_bandwidth_are_refused_at_start_up():
    # issue 16 item 7: attitude_frequency 100 and position_frequency 50 brought z to 0 in 6 s
    for name, value in (("attitude_frequency", 100.0), ("position_frequency", 50.0)):
        reason = _with(**{name: value})
        assert reason is not None and f"above {frequency_limit():.3g} rad/s" in reason
    assert _with(attitude_frequency=frequency_limit()) is None
    # the actuator model they are checked against is set at start-up only
    assert PARAMETERS["module_angle_bandwidth"][1].read_only
    assert _with(module_angle_bandwidth=30.0, attitude_frequency=15.0) is None


def test_every_dynamic_parameter_is_flight_locked_or_harmless():
    dynamic = {name for name, (_, d) in PARAMETERS.items() if not d.read_only}
    # future_stamp_tolerance only filters /odom by its stamp: not flight-locked
    assert dynamic - set(FLIGHT_LOCKED) == {"future_stamp_tolerance"}
    assert set(FLIGHT_LOCKED) <= dynamic
