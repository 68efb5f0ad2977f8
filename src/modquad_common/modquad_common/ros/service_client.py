"""What a service client must do before it can count on an answer (rmw_fastrtps, ROS 2 Jazzy).

``Client.wait_for_service()`` returns once *this client* has matched the server's request reader
and response writer. The server learns of the client's response reader through its own discovery,
which can come later: rmw_fastrtps' ``rmw_send_response`` then waits for it only for the response
writer's ``max_blocking_time`` (Fast DDS default 100 ms) and otherwise drops the answer ("client
will not receive response"; rclpy warns "failed to send response (timeout)" once per call site).
On a loaded machine (50 client processes starting at once on 2 cores) discovery takes longer than
that, and a request is served but its answer lost.

Once one answer of the server has reached a client, the server's response writer has matched that
client's reader, and it stays matched. So a client first sends a cheap probe request and waits
for its answer, re-sending it every :data:`PROBE_RETRY_PERIOD` s (a dropped probe costs nothing),
before it sends a request whose answer it cannot afford to lose: :func:`wait_for_response_path`.
"""

from __future__ import annotations

import time
from typing import Any

#: s between probe requests while no answer has come.
PROBE_RETRY_PERIOD = 1.0


def wait_for_response_path(
    client: Any,
    probe: Any,
    executor: Any,
    deadline: float,
    retry_period: float = PROBE_RETRY_PERIOD,
) -> int:
    """Send ``probe`` (a request the server answers at once, e.g. an invalid one) with
    ``client`` until an answer arrives, re-sending every ``retry_period`` s, spinning
    ``executor``; stop at ``deadline`` (``time.monotonic()`` s). Returns the probes sent when one
    was answered, 0 when none was by the deadline. Call it after ``wait_for_service``.
    """
    sent = 0
    while time.monotonic() < deadline:
        future = client.call_async(probe)
        sent += 1
        give_up = min(deadline, time.monotonic() + retry_period)
        while not future.done() and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=min(0.05, max(0.0, give_up - time.monotonic())))
        if future.done():
            return sent
        client.remove_pending_request(future)
    return 0


__all__ = ["PROBE_RETRY_PERIOD", "wait_for_response_path"]
