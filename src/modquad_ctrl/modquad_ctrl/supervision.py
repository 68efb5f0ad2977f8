"""What the controller reports about its flight: the status line and the /diagnostics record.

Pure (no rclpy): the node turns a :class:`FlightReport` into ``~/status`` (std_msgs/String) and
``/diagnostics`` (diagnostic_msgs/DiagnosticArray, one DiagnosticStatus named
:data:`DIAGNOSTIC_NAME`). Both are published when the **state** changes -- :meth:`FlightReport.key`
-- not when a number that moves every period does: the governor scale is reported, but only
whether the governor limits (scale < 1) is part of the state; a failsafe's reason names its
timeout, not the time since the last /odom.

Diagnostic key-values (strings, as DiagnosticStatus carries them), in this order:

========================= ===================================================================
key                       value
========================= ===================================================================
``phase``                 on_ground | takeoff | flight | landing | landed (:mod:`.flight_phases`)
``airborne``              true | false (takeoff, flight, landing)
``allocation_status``     ok | lateral_limited | weight_not_carried | torque_limited |
                          under_actuated
``reference_scale``       the flown share s of the reference (phase blend x governor), %.3f
``governor_scale``        the governor factor g (1.000: not limiting), %.3f
``governor_min_scale``    the smallest g since the previous publication, %.3f
``modules``               ``healthy`` or the faults (:meth:`.ModuleAvailability.describe`)
``safe_action``           none | level descent | thrust cut | largest world-z thrust, attitude
                          held | open-loop descent
``failsafe``              none | the reason
``structure_id``          the flown structure
========================= ===================================================================

Level: ERROR when the structure is under-actuated or a failsafe flies it, WARN when the
allocation cut something or the governor limits the reference, OK otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from .fault_tolerant import FaultStatus
from .flight_phases import FlightPhase

#: DiagnosticStatus.name of the controller's record.
DIAGNOSTIC_NAME = "controller_node: flight"
#: Levels (the values of diagnostic_msgs/DiagnosticStatus OK, WARN, ERROR).
OK, WARN, ERROR = 0, 1, 2
#: Below this the governor counts as limiting (the factor is 1 to rounding otherwise).
LIMITING = 1.0 - 1e-9


@dataclass(frozen=True)
class FlightReport:
    """One period's report (module docstring)."""

    structure_id: str
    phase: FlightPhase | None
    status: FaultStatus
    modules: str
    reference_scale: float = 1.0
    governor_scale: float = 1.0
    governor_min_scale: float = 1.0
    safe_action: str | None = None
    under_actuated_reason: str | None = None
    failsafe: str | None = None

    @property
    def level(self) -> int:
        """OK, WARN or ERROR (module docstring)."""
        if self.status is FaultStatus.UNDER_ACTUATED or self.failsafe:
            return ERROR
        if self.status is not FaultStatus.OK or self.governor_scale < LIMITING:
            return WARN
        return OK

    @property
    def status_text(self) -> str:
        """``~/status``: ``"<allocation status>; <modules>[; <phase>][; <reason>: <safe
        action> (safe action)][; failsafe: <reason>]"`` (the phase only when not flight).
        """
        text = f"{self.status.value}; {self.modules}"
        if self.phase is not None and self.phase is not FlightPhase.FLIGHT:
            text += f"; {self.phase.value}"
        if self.status is FaultStatus.UNDER_ACTUATED:
            reason = self.under_actuated_reason or "under-actuated"
            text += f"; {reason}: {self.safe_action or 'thrust cut'} (safe action)"
        if self.failsafe:
            text += f"; failsafe: {self.failsafe}"
        return text

    def key(self) -> tuple[object, ...]:
        """What a change of re-publishes (module docstring)."""
        return (
            self.structure_id,
            self.phase,
            self.status,
            self.modules,
            self.governor_scale < LIMITING,
            self.safe_action,
            self.failsafe,
        )

    def values(self) -> list[tuple[str, str]]:
        """The key-values of the module docstring, in order."""
        phase = self.phase
        return [
            ("phase", "none" if phase is None else phase.value),
            ("airborne", "true" if phase is not None and phase.airborne else "false"),
            ("allocation_status", self.status.value),
            ("reference_scale", f"{self.reference_scale:.3f}"),
            ("governor_scale", f"{self.governor_scale:.3f}"),
            ("governor_min_scale", f"{self.governor_min_scale:.3f}"),
            ("modules", self.modules),
            ("safe_action", self.safe_action or "none"),
            ("failsafe", self.failsafe or "none"),
            ("structure_id", self.structure_id),
        ]


__all__ = ["DIAGNOSTIC_NAME", "ERROR", "FlightReport", "LIMITING", "OK", "WARN"]
