"""Parameter descriptors of the modquad nodes (ranges are checked by rclpy at set time)."""

from __future__ import annotations

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


def describe(
    description: str,
    *,
    float_range: tuple[float, float] | None = None,
    int_range: tuple[int, int] | None = None,
    read_only: bool = False,
    constraints: str = "",
) -> ParameterDescriptor:
    """A descriptor with an optional closed float or integer range and a constraints text."""
    descriptor = ParameterDescriptor(
        description=description, read_only=read_only, additional_constraints=constraints
    )
    if float_range is not None:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float_range[0], to_value=float_range[1], step=0.0)
        ]
    if int_range is not None:
        descriptor.integer_range = [
            IntegerRange(from_value=int_range[0], to_value=int_range[1], step=1)
        ]
    return descriptor


def float_descriptor(
    description: str, low: float, high: float, read_only: bool = True
) -> ParameterDescriptor:
    """A float parameter in [low, high]; read-only unless told (the nodes' common case)."""
    return describe(description, float_range=(low, high), read_only=read_only)
