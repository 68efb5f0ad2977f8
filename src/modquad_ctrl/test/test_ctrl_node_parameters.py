"""controller_node's ``allocation`` parameter is described from the allocator table."""

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rcl_interfaces.msg")

from modquad_ctrl.allocators import (  # noqa: E402
    ALLOCATION_METHODS,
    ALLOCATORS,
    DEFAULT_ALLOCATION,
)
from modquad_ctrl.controller_node import PARAMETERS  # noqa: E402


def test_allocation_parameter_offers_and_describes_every_method_of_the_table():
    default, descriptor = PARAMETERS["allocation"]
    assert default == DEFAULT_ALLOCATION
    assert descriptor.additional_constraints == "one of: " + ", ".join(ALLOCATION_METHODS)
    assert descriptor.read_only
    for name, cls in ALLOCATORS.items():
        bound = "|F_i| <= available max thrust" if cls.bounded else "W F = u"
        assert f"{name} ({bound}" in descriptor.description
