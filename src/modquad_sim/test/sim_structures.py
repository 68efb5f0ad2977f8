"""Structures shared by the simulator core tests (built with the shared structure model)."""

import numpy as np

from modquad_common.inventory import Module
from modquad_common.structure import FlightStructure

MODULE_SIZE = 0.4


def equal_modules(n, mass=2.0, max_thrust=60.0):
    return tuple(Module(f"m{i + 1}", mass, (0.07, 0.07, 0.033), max_thrust) for i in range(n))


def square():
    """2 x 2 block of equal modules: d_i = (+-l/2, +-l/2, 0)."""
    return FlightStructure(
        equal_modules(4), np.array([[0, 0], [1, 0], [1, 1], [0, 1]]), MODULE_SIZE
    )


def lopsided():
    """An L of five different modules: J_S has an off-diagonal xy term."""
    modules = tuple(
        Module(
            f"m{i + 1}", mass, (0.02 + 0.01 * i, 0.03 + 0.01 * i, 0.04 + 0.005 * i), 40.0 + 5 * i
        )
        for i, mass in enumerate([1.2, 3.4, 2.2, 5.1, 1.7])
    )
    return FlightStructure(
        modules, np.array([[0, 0], [1, 0], [2, 0], [2, 1], [2, 2]]), MODULE_SIZE
    )
