"""Shared fixtures of the cross-package tests: installed executables as processes, and rclpy.

Every process started here and the rclpy context of the test process use LOCALHOST-only DDS
discovery and one ROS_DOMAIN_ID: the one the test runner set (ros2_ws/run_tests.sh picks a block
per run; under pytest-xdist the root conftest.py gives each worker its own), else one derived
from the pid. rclpy is imported only inside the fixtures, so test files
that need no ROS still run where rclpy is missing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
import os
from pathlib import Path
import signal
import subprocess
import time

from process_helpers import find_executable
import pytest

#: Seconds a process gets to exit after SIGINT before it is killed.
STOP_TIMEOUT = 10.0


def _ros_environment() -> dict[str, str]:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # 1..100: valid on Linux for any participant count; 0 is the domain other ROS users are on.
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    return dict(os.environ)


@pytest.fixture(scope="session")
def ros_env(tmp_path_factory) -> dict[str, str]:
    """Environment for ROS processes (also applied to this process, before rclpy starts)."""
    env = _ros_environment()
    env["ROS_LOG_DIR"] = str(tmp_path_factory.mktemp("ros_log"))
    env["PYTHONUNBUFFERED"] = "1"
    return env


class NodeProcess:
    """An installed executable running as its own process (own session, output to files)."""

    def __init__(self, command: Sequence[str], env: dict[str, str], log_dir: Path) -> None:
        self.command = list(command)
        log_dir.mkdir(parents=True, exist_ok=True)
        stem = Path(command[0]).name
        self.stdout_path = log_dir / f"{stem}.{time.monotonic_ns()}.out"
        self.stderr_path = log_dir / f"{stem}.{time.monotonic_ns()}.err"
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            self.popen = subprocess.Popen(
                self.command, env=env, stdout=out, stderr=err, start_new_session=True
            )

    @property
    def pid(self) -> int:
        return self.popen.pid

    def output(self) -> str:
        """Stdout + stderr so far."""
        return self.stdout_path.read_text(errors="replace") + self.stderr_path.read_text(
            errors="replace"
        )

    def wait_for_output(self, text: str, timeout: float) -> bool:
        """True once ``text`` appears in the output; False on timeout or when the process exits."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.output():
                return True
            if self.popen.poll() is not None:
                return text in self.output()
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = STOP_TIMEOUT) -> int | None:
        """SIGINT (like Ctrl-C), then SIGKILL after ``timeout`` s; returns the exit code."""
        if self.popen.poll() is None:
            try:
                os.kill(self.popen.pid, signal.SIGINT)
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=timeout)
            except ProcessLookupError:
                pass
        return self.popen.returncode


def _process_factory(env: dict[str, str], log_dir: Path):
    started: list[NodeProcess] = []

    def start(
        package: str, executable: str, *args: str, extra_env: dict[str, str] | None = None
    ) -> NodeProcess:
        command = [str(find_executable(package, executable)), *args]
        process = NodeProcess(command, {**env, **(extra_env or {})}, log_dir)
        started.append(process)
        return process

    return start, started


@pytest.fixture
def start_executable(ros_env, tmp_path) -> Callable[..., NodeProcess]:
    """``start(package, executable, *args, extra_env=None) -> NodeProcess``; every process is
    stopped (SIGINT, then SIGKILL) when the test ends.
    """
    start, started = _process_factory(ros_env, tmp_path / "processes")
    yield start
    for process in started:
        process.stop()


@pytest.fixture(scope="module")
def start_executable_module(ros_env, tmp_path_factory) -> Callable[..., NodeProcess]:
    """As :func:`start_executable`, but the processes live until the test module ends."""
    start, started = _process_factory(ros_env, tmp_path_factory.mktemp("processes"))
    yield start
    for process in started:
        process.stop()


class RosHelper:
    """One rclpy node of the test process, spun by hand with explicit timeouts."""

    def __init__(self, context) -> None:
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        self.context = context
        self.node = Node(f"modquad_test_{os.getpid()}", context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)

    def spin_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (remaining := deadline - time.monotonic()) > 0:
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spin until ``predicate()`` is true (returns True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(remaining, 0.05))
        return True

    def result(self, future, timeout: float):
        """The result of an rclpy future; fails the test after ``timeout`` s."""
        if not self.spin_until(future.done, timeout):
            pytest.fail(f"no answer within {timeout} s")
        return future.result()

    def call(self, client, request, timeout: float):
        """Call a service (waiting up to ``timeout`` s for it to appear and to answer)."""
        if not client.wait_for_service(timeout_sec=timeout):
            pytest.fail(f"service {client.srv_name} not available within {timeout} s")
        return self.result(client.call_async(request), timeout)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="session")
def rclpy_context(ros_env):
    """A session-wide rclpy context (LOCALHOST discovery, the run's ROS_DOMAIN_ID)."""
    rclpy = pytest.importorskip("rclpy")
    from rclpy.context import Context
    from rclpy.signals import SignalHandlerOptions

    context = Context()
    rclpy.init(
        context=context,
        domain_id=int(ros_env["ROS_DOMAIN_ID"]),
        signal_handler_options=SignalHandlerOptions.NO,
    )
    yield context
    context.try_shutdown()


@pytest.fixture(scope="module")
def ros(rclpy_context) -> RosHelper:
    """A test node + executor in the session context (one per test module)."""
    helper = RosHelper(rclpy_context)
    yield helper
    helper.close()
