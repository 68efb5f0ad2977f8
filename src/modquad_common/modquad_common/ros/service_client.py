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
for its answer, re-sending it after :data:`PROBE_RETRY_PERIOD` s, then twice as long each time up
to :data:`MAX_PROBE_RETRY_PERIOD` s (each dropped answer holds a server thread for the
``max_blocking_time``, so many clients must not probe fast), before it sends a request whose
answer it cannot afford to lose: :func:`wait_for_response_path`.

A matched path can still lose an answer: on a starved machine the server may take a client for
gone (its discovery lease ran out), and rmw_fastrtps then drops the answer without a warning.
:func:`call_reliably` therefore re-sends a request that got no answer in time, after making
sure of the path again (for requests that may be repeated).
"""

from __future__ import annotations

import time
from typing import Any

#: s before the first probe is re-sent while no answer has come (doubled after each probe).
PROBE_RETRY_PERIOD = 1.0
#: Longest wait between two probes, s.
MAX_PROBE_RETRY_PERIOD = 8.0


def wait_for_response_path(
    client: Any,
    probe: Any,
    executor: Any,
    deadline: float,
    retry_period: float = PROBE_RETRY_PERIOD,
) -> int:
    """Send ``probe`` (a request the server answers at once, e.g. an invalid one) with
    ``client`` until an answer arrives, re-sending after ``retry_period`` s and then twice as
    long each time (at most :data:`MAX_PROBE_RETRY_PERIOD`), spinning ``executor``; stop at
    ``deadline`` (``time.monotonic()`` s). Returns the probes sent when one was answered, 0 when
    none was by the deadline. Call it after ``wait_for_service``.
    """
    sent = 0
    period = retry_period
    while time.monotonic() < deadline:
        future = client.call_async(probe)
        sent += 1
        give_up = min(deadline, time.monotonic() + period)
        period = min(2.0 * period, MAX_PROBE_RETRY_PERIOD)
        while not future.done() and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=min(0.05, max(0.0, give_up - time.monotonic())))
        if future.done():
            return sent
        client.remove_pending_request(future)
    return 0


def call_reliably(
    client: Any,
    request: Any,
    probe: Any,
    executor: Any,
    deadline: float,
    answer_timeout: float,
) -> tuple[Any | None, int]:
    """``(answer, attempts)`` of ``request``: the response path is made sure first
    (:func:`wait_for_response_path`), then the request is sent; when no answer comes within
    ``answer_timeout`` s (the server may also have dropped it silently, having taken this client
    for gone when its discovery lease ran out on a starved machine), the path is made sure again
    and the request re-sent, until ``deadline``. ``answer`` is None when none came by then. For
    requests that may be repeated (a plan request is: a repeat is planned again or refused as
    busy).
    """
    attempts = 0
    while time.monotonic() < deadline:
        if not wait_for_response_path(client, probe, executor, deadline):
            break
        future = client.call_async(request)
        attempts += 1
        give_up = min(deadline, time.monotonic() + answer_timeout)
        while not future.done() and time.monotonic() < give_up:
            executor.spin_once(timeout_sec=min(0.05, max(0.0, give_up - time.monotonic())))
        if future.done():
            return future.result(), attempts
        client.remove_pending_request(future)
    return None, attempts


__all__ = [
    "MAX_PROBE_RETRY_PERIOD",
    "PROBE_RETRY_PERIOD",
    "call_reliably",
    "wait_for_response_path",
]
