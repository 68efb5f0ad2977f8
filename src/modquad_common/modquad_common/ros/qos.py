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

#: Depth of the request and response queues of /plan_structure (and of the action's services).
#: rclpy's default (KEEP_LAST 10) drops requests when more than 10 clients call at once
#: (measured: 50 clients at once, 10-12 answered). The planner takes and answers every request
#: (plans it or refuses it as busy) in milliseconds, so the queue only holds one burst: 256 is
#: five times the 50 simultaneous clients the node is tested with (~1.5 MB of 100-module
#: requests). Clients need the same depth for their responses: with Fast DDS every client's
#: response reader receives the responses to all clients and keeps its own, so with depth 10 a
#: burst of 50 loses ~30 answers that the node did send.
PLAN_SERVICE_QUEUE_DEPTH = 256
PLAN_SERVICE_QOS = QoSProfile(
    depth=PLAN_SERVICE_QUEUE_DEPTH,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
