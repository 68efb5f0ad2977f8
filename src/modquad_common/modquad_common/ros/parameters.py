"""Parameter descriptors of the modquad nodes, and the range check rclpy does not do.

rclpy checks a descriptor's ``floating_point_range`` / ``integer_range`` for single numbers at
set time, but ignores them for arrays: :func:`float_array_descriptor` documents an element-wise
range and :func:`range_violation` enforces it (and the scalar ranges, NaN and inf included), for a
node to call in its set-parameters callback before any state changes.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

from modquad_common.limits import quote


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


def float_array_descriptor(
    description: str,
    low: float,
    high: float,
    length: int | None = None,
    read_only: bool = True,
) -> ParameterDescriptor:
    """A float-array parameter whose every element lies in [low, high] (and, with ``length``,
    of exactly that many elements). rclpy applies ``floating_point_range`` to single doubles
    only, so nodes check arrays with :func:`range_violation` before applying a change.
    """
    count = f"{length} elements, " if length is not None else ""
    return describe(
        description,
        float_range=(low, high),
        read_only=read_only,
        constraints=f"{count}each finite and in [{low:g}, {high:g}]",
    )


def range_violation(
    name: str, value: object, descriptor: ParameterDescriptor, length: int | None = None
) -> str | None:
    """Why ``value`` breaks the ranges of ``descriptor`` (None when it does not): a number, or
    every element of an array (and its ``length``), against the float or integer range; NaN and
    inf are outside every range. Values are quoted bounded (:func:`~modquad_common.limits.quote`).
    """
    ranges = [(r.from_value, r.to_value) for r in descriptor.floating_point_range]
    ranges += [(r.from_value, r.to_value) for r in descriptor.integer_range]
    is_array = isinstance(value, (list, tuple)) or hasattr(value, "tolist")
    elements = list(value) if is_array else [value]  # type: ignore[call-overload]
    if is_array and length is not None and len(elements) != length:
        return f"{name} must have {length} elements, got {len(elements)}"
    if not ranges:
        return None
    low, high = ranges[0]
    for index, element in enumerate(elements):
        where = f"{name}[{index}]" if is_array else name
        if isinstance(element, bool) or not isinstance(element, (int, float)):
            return f"{where} must be a number, got {quote(element)}"
        if not (math.isfinite(element) and low <= element <= high):
            return f"{where} must be finite and in [{low:g}, {high:g}], got {quote(element)}"
    return None
