"""QoS profiles every node agrees on (one definition: a drifted copy silently breaks a topic)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

#: Latched topics (/flight_structure, /structure_markers): reliable, transient local, depth 1,
#: so the last layout stays available to subscribers that join later.
LATCHED_QOS = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)
