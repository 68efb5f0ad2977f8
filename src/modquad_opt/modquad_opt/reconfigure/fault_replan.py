"""From a fault report to a re-plan request: the flying structure with dead modules passive.

Pure core of ``modquad-replan-fault`` (``fault_replan_cli``): given the structure being flown and
the ids of the modules the simulator reports dead (``/module_states`` health DEAD), the current
structure is rebuilt with those modules passive (max_thrust 0: they are dead weight now, also in
the docking steps before they are dropped), and the new inventory either keeps them passive in
place or drops them (``drop=True``).
"""

from __future__ import annotations

from collections.abc import Iterable
import dataclasses

from modquad_common.errors import ModquadError
from modquad_common.inventory import Module
from modquad_common.structure import FlightStructure


class FaultReplanError(ModquadError):
    """The fault report does not fit the structure (unknown module ids, nothing dead)."""


def passive_inventories(
    flying: FlightStructure, dead_ids: Iterable[str], drop: bool
) -> tuple[FlightStructure, tuple[Module, ...]]:
    """The current structure with ``dead_ids`` passive, and the inventory to re-plan.

    Returns
    -------
    current : FlightStructure
        ``flying`` with the dead modules' max_thrust set to 0 (same cells).
    modules : tuple[Module, ...]
        The new inventory: every module, dead ones passive (``drop=False``) or left out (``drop``).
    """
    dead = set(dead_ids)
    if not dead:
        raise FaultReplanError("no dead module reported: nothing to re-plan")
    known = {m.id for m in flying.modules}
    unknown = sorted(dead - known)
    if unknown:
        raise FaultReplanError(
            f"dead module(s) {', '.join(unknown)} are not in the flying structure"
        )
    modules = tuple(
        dataclasses.replace(m, max_thrust=0.0) if m.id in dead else m for m in flying.modules
    )
    current = FlightStructure(modules, flying.cells, flying.module_size)
    new = tuple(m for m in modules if not (drop and m.id in dead))
    return current, new


def dead_module_ids(
    structure: FlightStructure, health: Iterable[int], dead_code: int
) -> tuple[str, ...]:
    """Ids of the modules whose health code equals ``dead_code`` (one code per module, in
    structure order, as on /module_states).
    """
    codes = list(health)
    if len(codes) != structure.n:
        raise FaultReplanError(
            f"{len(codes)} health codes for a structure of {structure.n} modules"
        )
    return tuple(
        m.id for m, code in zip(structure.modules, codes, strict=False) if code == dead_code
    )
