"""The callback guard of the nodes and the future-stamp check (issue 7: no callback raises out of
the executor; a stamp cannot defeat a timeout).
"""

from __future__ import annotations

import pytest

rclpy = pytest.importorskip("rclpy")

from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from modquad_common.ros.callback_guard import (  # noqa: E402
    guard_callback,
    GuardedNode,
    MAX_REASON_CHARS,
    short_reason,
)
from modquad_common.ros.throttle import KeyedThrottle  # noqa: E402
from modquad_common.stamps import check_stamp_not_ahead, FutureStampError, NS_PER_S  # noqa: E402

TIMEOUT = 15.0


def test_future_stamp_check_at_the_tolerance_boundary():
    tolerance = NS_PER_S // 20
    check_stamp_not_ahead(
        10 * NS_PER_S + tolerance, 10 * NS_PER_S, tolerance, "sim time"
    )  # at it: accepted
    check_stamp_not_ahead(
        0, 10 * NS_PER_S, tolerance, "sim time"
    )  # the past is not this check's business
    with pytest.raises(
        FutureStampError, match=r"ahead of sim time 10.000 s \(future_stamp_tolerance 0.05 s\)"
    ):
        check_stamp_not_ahead(10 * NS_PER_S + tolerance + 1, 10 * NS_PER_S, tolerance, "sim time")
    with pytest.raises(FutureStampError, match="stamp 2147483647.000 s"):
        check_stamp_not_ahead((2**31 - 1) * NS_PER_S, 0, tolerance, "sim time")


def test_keyed_throttle_reports_each_key_and_counts_what_it_held_back():
    now = [0.0]
    lines: list[str] = []
    throttle = KeyedThrottle(lines.append, period=2.0, keys=2, clock=lambda: now[0])
    assert throttle("a", "a1") and throttle("b", "b1")
    assert not throttle("a", "a2") and not throttle("a", "a3")
    now[0] = 2.0
    assert throttle("a", "a4")
    assert lines == ["a1", "b1", "a4 (2 more like it since the last report)"]
    throttle("c", "c1")  # a third key: the least recently logged one ("b") is forgotten
    assert throttle("b", "b2")


def test_guard_returns_a_refusal_and_bounds_the_reason():
    lines: list[str] = []
    throttle = KeyedThrottle(lines.append)

    def broken_service(request, response):
        raise ZeroDivisionError("x" * 10 * MAX_REASON_CHARS)

    response = guard_callback(broken_service, "service /x", throttle, service=True)(
        Trigger.Request(), Trigger.Response()
    )
    assert not response.success and response.message.startswith(
        "internal error: ZeroDivisionError: xxx"
    )
    assert len(response.message) <= MAX_REASON_CHARS + len("internal error: ")
    assert (
        len(short_reason(KeyError("a\nb"))) < 20
        and lines
        and "service /x: unhandled ZeroDivisionError" in lines[0]
    )


def test_a_guarded_node_keeps_serving_after_its_callbacks_raise(ros):
    calls = {"messages": 0, "timer": 0}

    class Fragile(GuardedNode):
        def __init__(self):
            super().__init__("fragile_guard_test", context=ros.context)
            self.create_subscription(String, "/guard_test", self.on_message, 10)
            self.create_service(Trigger, "/guard_test_service", self.on_request)
            self.create_timer(0.01, self.on_timer)

        def on_message(self, msg):
            calls["messages"] += 1
            raise RuntimeError(f"cannot digest {msg.data!r}")

        def on_request(self, request, response):
            raise IndexError("index 6 is out of bounds")

        def on_timer(self):
            calls["timer"] += 1
            raise ValueError("timer bug")

    node = Fragile()
    ros.executor.add_node(node)
    publisher = ros.node.create_publisher(String, "/guard_test", 10)
    client = ros.node.create_client(Trigger, "/guard_test_service")
    try:
        assert ros.spin_until(lambda: publisher.get_subscription_count() >= 1, TIMEOUT)
        for k in range(3):
            publisher.publish(String(data=f"bad {k}"))
        assert ros.spin_until(lambda: calls["messages"] == 3 and calls["timer"] >= 3, TIMEOUT)
        for _ in range(2):  # answered every time, with the reason
            response = ros.call(client, Trigger.Request(), TIMEOUT)
            assert (
                not response.success
                and response.message == "internal error: IndexError: index 6 is out of bounds"
            )
    finally:
        ros.executor.remove_node(node)
        ros.node.destroy_client(client)
        ros.node.destroy_publisher(publisher)
        node.destroy_node()


SPIN_SCRIPT = """
import sys
from rclpy.node import Node
from modquad_common.ros.node_main import spin_node

class Unguarded(Node):  # a plain Node: only spin_node stands between its bug and the executor
    def __init__(self):
        super().__init__("unguarded_spin_test")
        self.ticks = 0
        self.create_timer(0.05, self.broken)
        self.create_timer(0.05, self.alive)

    def broken(self):
        raise ValueError("a bug no validation foresaw")

    def alive(self):
        self.ticks += 1
        print(f"alive {self.ticks}", flush=True)

sys.exit(spin_node(Unguarded, "unguarded_spin_test"))
"""


def test_spin_node_survives_an_exception_escaping_a_callback(ros_env, tmp_path):
    import signal
    import subprocess
    import sys
    import time

    log = tmp_path / "spin.log"
    with open(log, "w") as out:
        process = subprocess.Popen(
            [sys.executable, "-c", SPIN_SCRIPT], env=ros_env, stdout=out, stderr=subprocess.STDOUT
        )
    try:
        deadline = time.monotonic() + TIMEOUT
        while "alive 20" not in log.read_text() and process.poll() is None:
            assert time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        process.send_signal(signal.SIGINT)
        assert process.wait(timeout=TIMEOUT) == 0, log.read_text()
    finally:
        if process.poll() is None:
            process.kill()
    text = log.read_text()
    assert "a callback raised ValueError: a bug no validation foresaw" in text
    assert "the node keeps spinning" in text and "Traceback" not in text
