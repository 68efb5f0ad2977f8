"""Mass model of a heterogeneous module, used to build the shipped inventories.

A module is a quadcopter of mass ``FRAME_MASS`` (airframe, battery, cubic docking frame of side l)
plus equipment (camera, lidar, arm, computer) of mass ``m_e = m - FRAME_MASS`` mounted under the
frame, as in the paper's Fig. 1. Principal moments about the module centre (kg m^2):

* frame: a uniform solid cube of side l: J = FRAME_MASS l^2 / 6 about every axis;
* equipment: a uniform square plate of side l/2, its centre l/2 below the module centre:
  Jx = Jy = m_e ((l/2)^2 / 12 + (l/2)^2) (parallel axis), Jz = m_e (l/2)^2 / 6.

So Jx = Jy (xy-isotropic, which lets the exhaustive baseline use 90 degree rotations) and heavier
modules have larger roll/pitch inertia. The vertical offset of the equipment's mass is neglected in
d_i (d_i has z = 0), as in the paper's model.
"""

from __future__ import annotations

import numpy as np

from .inventory import Module

#: Quadcopter + docking frame, kg (the paper's lightest module is 1 kg: no equipment).
FRAME_MASS = 1.0
#: Max thrust of a module's quadcopter, N: 4 motors of 15 N with 10-inch propellers. A 5.5 kg
#: module alone hovers at 54 N (90 %); in a structure the load is shared (about M g / n per
#: module).
MAX_THRUST = 60.0
#: rad/s, closed-loop bandwidth of a module's own attitude loop, with which it turns its thrust
#: direction (tilt and twist on the passive gimbal): about 10 rad/s for this class of quadcopter.
#: The simulator's default angle lag is its inverse; the controller keeps its loops below it
#: (modquad_ctrl.flight_safety).
MODULE_ANGLE_BANDWIDTH = 10.0
#: Paper Sec. V-B: module masses drawn from U(1, 5.5) kg.
MASS_RANGE = (1.0, 5.5)
#: Default module size l, m: the side of the cubic docking frame. 0.4 m fits a quadcopter with
#: 10-inch propellers (rotor span ~0.35 m), the class that lifts the 1-5.5 kg modules of the paper.
DEFAULT_MODULE_SIZE = 0.4


def module_inertia(mass: float, module_size: float) -> tuple[float, float, float]:
    """Principal moments (Jx, Jy, Jz), kg m^2, of a module of total ``mass`` kg (>= FRAME_MASS)
    with a docking frame of side ``module_size`` m.
    """
    if mass < FRAME_MASS:
        raise ValueError(f"a module weighs at least the frame's {FRAME_MASS} kg, got {mass}")
    equipment = mass - FRAME_MASS
    half = module_size / 2.0
    frame = FRAME_MASS * module_size**2 / 6.0
    roll_pitch = frame + equipment * (half**2 / 12.0 + half**2)
    yaw = frame + equipment * half**2 / 6.0
    return (roll_pitch, roll_pitch, yaw)


def rounded_inertia(inertia: tuple[float, float, float]) -> tuple[float, float, float]:
    """Principal moments rounded to 1e-6 kg m^2, as the shipped inventory files hold them."""
    jx, jy, jz = (float(round(j, 6)) for j in inertia)
    return jx, jy, jz


def random_inventory(
    n: int,
    rng: np.random.Generator,
    module_size: float,
    mass_range: tuple[float, float] = MASS_RANGE,
    max_thrust: float = MAX_THRUST,
    prefix: str = "m",
) -> tuple[Module, ...]:
    """N modules with masses drawn U(mass_range) kg from ``rng`` and inertias from the model."""
    masses = rng.uniform(mass_range[0], mass_range[1], size=n)
    width = len(str(n))
    return tuple(
        Module(
            id=f"{prefix}{k + 1:0{width}d}",
            mass=float(round(m, 4)),
            inertia=rounded_inertia(module_inertia(float(round(m, 4)), module_size)),
            max_thrust=max_thrust,
        )
        for k, m in enumerate(masses)
    )


#: The shipped inventories: name -> (n, seed, description). Regenerate the files with
#: ``python -m modquad_common.make_inventories`` (deterministic).
SHIPPED = {
    "five_equal": (5, None, "five equal 2 kg modules (paper Fig. 3): the plus shape is optimal"),
    "case1": (30, 2024_1, "paper case 1: 30 modules, masses U(1, 5.5) kg"),
    "case2": (37, 2024_2, "paper case 2: 37 modules, masses U(1, 5.5) kg"),
}
