"""What a client does against answers the DDS layer drops (issue 16 item 10): probe until an
answer comes, then send; re-send (after probing again) when an answer does not come.

The client, its futures and the executor are fakes that drop a chosen number of answers, so the
protocol is checked deterministically; the burst over DDS is
benchmarks/bench_robustness_planner.py.
"""

from __future__ import annotations

from modquad_common.ros.service_client import (
    call_reliably,
    MAX_PROBE_RETRY_PERIOD,
    wait_for_response_path,
)


class Clock:
    """A fake monotonic clock that the fake executor advances."""

    def __init__(self) -> None:
        self.now = 0.0


class Future:
    """An rclpy future that is done only when it has an answer."""

    def __init__(self, answer=None) -> None:
        self.answer = answer

    def done(self) -> bool:
        return self.answer is not None

    def result(self):
        return self.answer


class DroppingClient:
    """Answers a request only after ``drops`` requests were dropped (as rmw_fastrtps drops the
    answers to a client whose response reader it has not matched yet).
    """

    def __init__(self, drops: int) -> None:
        self.drops = drops
        self.sent: list[object] = []
        self.removed = 0

    def call_async(self, request) -> Future:
        self.sent.append(request)
        if len(self.sent) <= self.drops:
            return Future()
        return Future(answer=("answer to", request))

    def remove_pending_request(self, _future) -> None:
        self.removed += 1


class Executor:
    """Spinning only lets the fake time pass."""

    def __init__(self, clock: Clock) -> None:
        self.clock = clock

    def spin_once(self, timeout_sec: float) -> None:
        self.clock.now += max(timeout_sec, 0.01)


def patched_clock(monkeypatch) -> Clock:
    import modquad_common.ros.service_client as module

    clock = Clock()
    monkeypatch.setattr(module.time, "monotonic", lambda: clock.now)
    return clock


def test_probes_are_resent_with_back_off_until_one_is_answered(monkeypatch):
    clock = patched_clock(monkeypatch)
    client = DroppingClient(drops=5)
    assert wait_for_response_path(client, "probe", Executor(clock), deadline=1000.0) == 6
    assert client.sent == ["probe"] * 6 and client.removed == 5
    # 1 + 2 + 4 + 8 + 8 s of waiting: doubled, at most MAX_PROBE_RETRY_PERIOD
    assert (
        1 + 2 + 4 + MAX_PROBE_RETRY_PERIOD * 2
        <= clock.now
        < 1 + 2 + 4 + MAX_PROBE_RETRY_PERIOD * 2 + 1
    )


def test_no_answer_by_the_deadline_is_reported_not_waited_for(monkeypatch):
    clock = patched_clock(monkeypatch)
    assert wait_for_response_path(DroppingClient(drops=10**6), "probe", Executor(clock), 30.0) == 0
    assert clock.now >= 30.0


def test_a_request_whose_answer_is_dropped_is_resent_after_a_new_probe(monkeypatch):
    clock = patched_clock(monkeypatch)
    client = DroppingClient(drops=0)
    # the probe is answered, then the server drops the request's answer (it took the client for
    # gone), then answers everything again
    answers = iter([True, False, True, True])

    def call_async(request):
        client.sent.append(request)
        return Future(answer=("answer to", request)) if next(answers) else Future()

    client.call_async = call_async
    answer, attempts = call_reliably(
        client, "plan", "probe", Executor(clock), deadline=100.0, answer_timeout=10.0
    )
    assert answer == ("answer to", "plan") and attempts == 2
    assert client.sent == ["probe", "plan", "probe", "plan"]


def test_a_client_without_a_path_never_sends_its_request(monkeypatch):
    clock = patched_clock(monkeypatch)
    client = DroppingClient(drops=10**6)
    answer, attempts = call_reliably(client, "plan", "probe", Executor(clock), 50.0, 10.0)
    assert answer is None and attempts == 0 and "plan" not in client.sent
