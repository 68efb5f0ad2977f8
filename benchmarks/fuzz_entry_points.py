"""Seeded fuzz of the entry points that came with faults, re-planning and bag recovery (issue 16).

    source ros2_ws/env.sh
    python benchmarks/fuzz_entry_points.py [--seed 16] [--groups replan inject replan-cli from
        fly bag params] [--verbose]

Every case is drawn from ``numpy.random.default_rng(seed)`` and judged by the documented contract
of its entry point (never by what the code happens to do):

* ``replan``: ``/plan_structure`` re-plan requests (source given / last published) to the
  installed planner_node: one field per case made hostile (``current_structure.module_size``,
  ``lambda3``, ``method``, ``max_moves``, ``time_limit``, ``source``, the AIM, positions, ids,
  modules), the others valid. A value outside its documented range must be refused
  (``success=false`` naming the field); a valid one answered; ``lambda3`` and ``method`` honoured
  or refused, never dropped (a success must say what was used); no internal error; the reply
  echoes at most ``ECHO_LIMIT`` characters.
* ``inject``: simulator_node ``~/inject_fault`` (lockstep, so sim time stands still): module id,
  kind, factor and at_time, hostile or valid; acceptance must match the srv's documentation
  (at_time up to ``MAX_FAULT_TIME`` inclusive, factor in [0, 1) for weak), replies and log lines
  bounded.
* ``replan-cli``: ``modquad-replan-fault`` arguments (timeouts, seeds, move limits, topic names).
* ``from``: ``modquad-plan INVENTORY --from FILE``: hostile structure files and options
  (``--lambda3``, ``--method`` with ``--from`` must be honoured in the written file or refused).
* ``fly``: ``modquad-fly FILE``: hostile structure / inventory files (deep nesting, a 1.4 MB
  YAML, alias bombs, FIFOs, devices, huge numbers).
* ``bag``: ``modquad-inspect BAG [--recover]`` on damaged bags: metadata.yaml replaced by hostile
  documents, FIFOs and devices, MCAP bytes flipped in a chunk or a log time, truncated files.
  A damaged metadata.yaml is refused in one line; ``--recover`` rebuilds it from an intact MCAP
  (every message back) and keeps every intact record of a damaged one.

* ``params``: parameter sets (the standard parameter services, what ``ros2 param set`` calls)
  of a simulator_node + controller_node pair hovering at 1 m in lockstep: the values of issue 16
  items 6-7 verbatim, then random flight-locked controller parameters (plausible and hostile
  values: refused while airborne), unlocked ones (``future_stamp_tolerance``: in range accepted),
  read-only ones (refused) and the simulator's noise stds (accepted up to their documented
  plausible maxima). After each case the structure must keep its height within
  ``PARAMS_HEIGHT_TOLERANCE`` for ``PARAMS_WINDOW`` s of sim time and the lockstep flight must go
  on (a case that breaks the hover restarts the pair for the next one).

A command line case runs under a ``CHILD_ADDRESS_SPACE`` address-space limit and fails on a
traceback, a hang (``CASE_TIMEOUT`` s), more than ``MEMORY_LIMIT_MB`` of peak memory, an exit
status or outcome the contract does not allow, not exactly one ``error:`` line for refused input,
or more than ``ECHO_LIMIT`` characters of output for it. Prints each group's "N cases, F
failures", every failure with its reason (``--verbose``: every case), then the summary line "N
cases, F failures". Nodes run on ROS_DOMAIN_ID from the environment (LOCALHOST discovery), their
topics remapped to names (or a namespace) of their own.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import re
import resource
import shutil
import signal
import subprocess
import tempfile
import time

import numpy as np
import yaml

#: Wall seconds a command line case may take before it counts as a hang (2 shared cores).
CASE_TIMEOUT = 60.0
#: Peak resident memory a command line case may use, MB (python + rclpy + numpy ~ 150 MB).
MEMORY_LIMIT_MB = 400
#: Address space each command line case runs under (RLIMIT_AS), bytes: a case that would read
#: /dev/zero into memory fails with a MemoryError here instead of taking the shared machine's RAM
#: (old code once reached 22 GB and was OOM-killed); rclpy + Fast DDS + numpy map ~1 GiB.
CHILD_ADDRESS_SPACE = 2 * 1024**3
#: Characters of output (stdout + stderr) a refused command line case may print, and characters
#: of a service reply message.
ECHO_LIMIT = 2000
#: Longest line a node may log while the fuzz runs, characters.
LOG_LINE_LIMIT = 2000
#: Seconds to wait for a service answer.
ANSWER_TIMEOUT = 60.0
#: The groups; each draws from its own child of the seed, in this order (a new group goes last, so
#: the cases of the others stay those of the earlier runs).
GROUPS = ("replan", "inject", "replan-cli", "from", "fly", "bag", "params")
HUGE_TEXT = "x" * 1_000_000


@dataclass
class Outcome:
    """What a case did and whether the contract held."""

    name: str
    failures: list[str] = field(default_factory=list)
    detail: str = ""

    def fail(self, reason: str) -> None:
        self.failures.append(reason)


@dataclass(frozen=True)
class Process:
    """A finished (or killed) command: exit status, output, wall time, peak memory."""

    returncode: int | None
    stdout: str
    stderr: str
    wall: float
    max_rss_mb: float
    timed_out: bool


def _limit_address_space() -> None:
    """In the child before exec: at most :data:`CHILD_ADDRESS_SPACE` bytes of address space."""
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_ADDRESS_SPACE, CHILD_ADDRESS_SPACE))


def run_command(command: Sequence[str], env: dict[str, str], timeout: float = CASE_TIMEOUT):
    """Run ``command`` under :data:`CHILD_ADDRESS_SPACE`; kill it (and its group) after
    ``timeout`` s. Peak RSS from wait4.
    """
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.monotonic()
        process = subprocess.Popen(
            list(command),
            env=env,
            stdout=out,
            stderr=err,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=_limit_address_space,
        )
        timed_out = False
        status, usage = 0, None
        while True:
            pid, status, usage = os.wait4(process.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - start > timeout:
                timed_out = True
                os.killpg(process.pid, signal.SIGKILL)
                _, status, usage = os.wait4(process.pid, 0)
                break
            time.sleep(0.02)
        process.returncode = os.waitstatus_to_exitcode(status)
        wall = time.monotonic() - start
        out.seek(0)
        err.seek(0)
        return Process(
            None if timed_out else process.returncode,
            out.read().decode(errors="replace"),
            err.read().decode(errors="replace"),
            wall,
            (usage.ru_maxrss / 1024.0) if usage is not None else 0.0,
            timed_out,
        )


def judge_command(outcome: Outcome, result: Process, expect: str, prog: str) -> None:
    """The command line contract: ``expect`` is "accept" (exit 0), "reject" (exit 1 or 2 with
    one ``error:`` line) or "either".
    """
    text = result.stdout + result.stderr
    if result.timed_out:
        outcome.fail(f"no exit within {CASE_TIMEOUT:g} s (hang)")
        return
    if "Traceback (most recent call last)" in text:
        last = [line for line in result.stderr.strip().splitlines() if line][-1:]
        outcome.fail(f"traceback: {(last or ['?'])[0][:160]}")
    if result.max_rss_mb > MEMORY_LIMIT_MB:
        outcome.fail(f"peak memory {result.max_rss_mb:.0f} MB > {MEMORY_LIMIT_MB} MB")
    if re.search(r"\bno a\b|\ban a\b", text):
        outcome.fail("garbled text ('no a' / 'an a')")
    code = result.returncode
    if code < 0:
        outcome.fail(f"killed by signal {-code}")
        return
    if expect == "accept" and code != 0:
        outcome.fail(f"valid input refused: exit {code}: {result.stderr.strip()[-200:]}")
    if expect == "reject" and code == 0:
        outcome.fail("invalid input accepted (exit 0)")
    if code != 0 and "Traceback" not in text:
        errors = [line for line in result.stderr.splitlines() if "error:" in line]
        if len(errors) != 1:
            outcome.fail(f"{len(errors)} 'error:' lines on stderr (want 1): {text[-200:]!r}")
        elif not errors[0].startswith(f"{prog}: error:"):
            outcome.fail(f"error line not '{prog}: error: ...': {errors[0][:120]!r}")
        if len(text) > ECHO_LIMIT:
            outcome.fail(f"{len(text)} characters of output for refused input")
    outcome.detail = f"exit {code}, {result.wall:.1f} s, {result.max_rss_mb:.0f} MB"


# ------------------------------------------------------------------ shared fixtures


def ros_environment() -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("ROS_DOMAIN_ID", "160")
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


def installed(package: str, relative: str) -> Path:
    """A file of an installed package (``lib/<pkg>/<exe>`` or ``share/<pkg>/...``)."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / relative
        if prefix and candidate.exists():
            return candidate
    raise SystemExit(f"{package}: {relative} is not installed: source ros2_ws/env.sh")


def small_plan(seed: int = 3, n: int = 6):
    """(modules, plan result) of a small random inventory (re-plans of it are exact and fast)."""
    from modquad_common.module_model import random_inventory
    from modquad_opt.planner import plan, PlannerSettings

    modules = random_inventory(n, np.random.default_rng(seed), 0.4)
    return modules, plan(modules, PlannerSettings(seed=seed))


# ------------------------------------------------------------------ replan (service)

REPLAN_FIELDS = (
    "module_size",
    "lambda3",
    "method",
    "max_moves",
    "time_limit",
    "source",
    "aim",
    "positions",
    "module_id",
    "modules",
)


#: What the refusal of a hostile field must name (regular expression).
REPLAN_REASON = {
    "module_size": "module_size",
    "lambda3": "lambda3",
    "method": "method",
    "max_moves": "max_moves",
    "time_limit": "time_limit",
    "source": "source",
    "aim": "aim|dock|face|link",
    "positions": "position",
    "module_id": r"\bid",
    "modules": "module",
}


def replan_cases(rng: np.random.Generator, count: int) -> list[tuple[str, object, str]]:
    """(field, value, expected) with expected "accept", "reject" or "honour-or-refuse"."""
    from modquad_common import limits

    values: dict[str, list[tuple[object, str]]] = {
        "module_size": [
            (100.0, "reject"),
            (0.001, "reject"),
            (1e-300, "reject"),
            (5e-324, "reject"),
            (math.nan, "reject"),
            (math.inf, "reject"),
            (-0.25, "reject"),
            (0.0, "reject"),
            (1e308, "reject"),
            (limits.MIN_MODULE_SIZE, "accept"),
            (limits.MAX_MODULE_SIZE, "accept"),
            (0.25, "accept"),
            (0.5, "accept"),
        ],
        "lambda3": [
            (-1.0, "accept"),
            (0.0, "accept"),
            (5.0, "honour-or-refuse"),
            (1e-3, "honour-or-refuse"),
            (math.nan, "reject"),
            (math.inf, "reject"),
            (limits.MAX_LAMBDA * 10, "reject"),
        ],
        "method": [
            ("", "accept"),
            ("reconfigure", "accept"),
            ("ga1", "honour-or-refuse"),
            ("ga2", "honour-or-refuse"),
            ("default", "honour-or-refuse"),
            ("exhaustive", "honour-or-refuse"),
            ("bogus", "reject"),
            (HUGE_TEXT, "reject"),
            ("\x00\n", "reject"),
        ],
        "max_moves": [
            (-1, "accept"),
            (0, "accept"),
            (1, "accept"),
            (3, "accept"),
            (2**31 - 1, "accept"),
            (-(2**31), "accept"),
        ],
        "time_limit": [
            (-1.0, "accept"),
            (0.0, "accept"),
            (5.0, "accept"),
            (math.nan, "reject"),
            (math.inf, "reject"),
            (1e9, "reject"),
            (-math.inf, "accept"),
        ],
        "source": [(1, "accept"), (2, "accept"), (3, "reject"), (255, "reject")],
        "aim": [("short", "reject"), ("self-link", "reject"), ("huge", "reject")],
        "positions": [("shifted", "reject"), ("missing", "reject"), ("nan", "reject")],
        "module_id": [("", "reject"), (HUGE_TEXT, "reject"), ("duplicate", "reject")],
        "modules": [("empty", "reject"), ("two", "reject"), ("nan-mass", "reject")],
    }
    cases = []
    for _ in range(count):
        name = REPLAN_FIELDS[int(rng.integers(len(REPLAN_FIELDS)))]
        value, expected = values[name][int(rng.integers(len(values[name])))]
        cases.append((name, value, expected))
    return cases


def replan_request(name: str, value: object, modules, result, stamp):
    """A valid SOURCE_GIVEN re-plan request with ``name`` set to ``value``."""
    from geometry_msgs.msg import Point

    from modquad_common.ros.structure_msgs import modules_to_msgs
    from modquad_msgs.srv import PlanStructure
    from modquad_opt.ros.conversions import structure_to_msg

    current = structure_to_msg(result, stamp, "fuzz-current")
    request = PlanStructure.Request(
        modules=modules_to_msgs(modules),
        method="",
        seed=1,
        time_limit=10.0,
        lambda3=-1.0,
        source=PlanStructure.Request.SOURCE_GIVEN,
        current_structure=current,
        max_moves=-1,
        pareto=False,
    )
    n = len(modules)
    if name == "module_size":
        # positions consistent with the size, so only the size itself can be refused
        scale = float(value) / result.structure.module_size
        current.module_size = float(value)
        if math.isfinite(scale):
            current.positions = [
                Point(x=p.x * scale, y=p.y * scale, z=p.z * scale) for p in current.positions
            ]
    elif name in ("lambda3", "time_limit"):
        setattr(request, name, float(value))
    elif name == "method":
        request.method = str(value)
    elif name in ("max_moves", "source"):
        setattr(request, name, int(value))
    elif name == "aim":
        aim = list(current.aim)
        if value == "short":
            aim = aim[:-1]
        elif value == "self-link":
            aim[0] = 1
        else:
            aim[0] = 2**31 - 1
        current.aim = aim
    elif name == "positions":
        if value == "shifted":
            current.positions[0].x += 0.1
        elif value == "missing":
            current.positions = current.positions[:-1]
        else:
            current.positions[0].y = math.nan
    elif name == "module_id":
        if value == "duplicate":
            current.modules[1].id = current.modules[0].id
        else:
            current.modules[0].id = str(value)
    elif name == "modules":
        if value == "empty":
            request.modules = []
        elif value == "two":
            request.modules = request.modules[:2]
        else:
            request.modules[n - 1].mass = math.nan
    return request


def judge_replan(outcome: Outcome, name: str, value: object, expected: str, answer) -> None:
    if answer is None:
        outcome.fail(f"no answer within {ANSWER_TIMEOUT:g} s")
        return
    message = answer.message
    if len(message) > ECHO_LIMIT:
        outcome.fail(f"reply message of {len(message)} characters")
    if "internal error" in message:
        outcome.fail(f"internal error: {message[:160]}")
    shown = message[:160]
    if expected == "accept" and not answer.success:
        outcome.fail(f"valid {name} refused: {shown}")
    elif expected == "reject":
        if answer.success:
            outcome.fail(f"invalid {name} accepted (message {shown!r})")
        elif not re.search(REPLAN_REASON[name], message, re.IGNORECASE):
            outcome.fail(f"invalid {name} refused without naming it: {shown!r}")
    elif expected == "honour-or-refuse" and answer.success:
        if name == "method" and answer.structure.method != value:
            said = str(value) in message
            if not said:
                outcome.fail(
                    f"method {value!r} dropped silently: answered as "
                    f"{answer.structure.method!r}, message {shown!r}"
                )
        if name == "lambda3" and "lambda3" not in message:
            outcome.fail(f"lambda3 {value} answered with success, message {shown!r}")
    outcome.detail = f"success={answer.success} {shown!r}"


def node_survived(label: str, node_log: Path, process: subprocess.Popen, name: str) -> Outcome:
    """The check after a service group: every line of the node's log within LOG_LINE_LIMIT
    characters, and the node still running.
    """
    long_lines = [
        line
        for line in node_log.read_text(errors="replace").splitlines()
        if len(line) > LOG_LINE_LIMIT
    ]
    check = Outcome(f"{label} node log lines bounded")
    if long_lines:
        check.fail(
            f"{len(long_lines)} log lines over {LOG_LINE_LIMIT} characters "
            f"(longest {max(map(len, long_lines))})"
        )
    if process.poll() is not None:
        check.fail(f"{name} exited ({process.returncode})")
    return check


def stop_node(process: subprocess.Popen) -> int:
    """SIGINT a node process (if still running) and wait for it; SIGKILL after 15 s."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
    try:
        return process.wait(15)
    except subprocess.TimeoutExpired:
        process.kill()
        return process.wait()


def fuzz_replan(rng: np.random.Generator, count: int, work: Path) -> list[Outcome]:
    import rclpy
    from rclpy.node import Node

    from modquad_common.ros.qos import PLAN_SERVICE_QOS
    from modquad_msgs.srv import PlanStructure

    modules, result = small_plan()
    node_log = work / "planner_node.log"
    service = "/fuzz_plan_structure"
    with open(node_log, "w") as log:
        planner = subprocess.Popen(
            [
                str(installed("modquad_opt", "lib/modquad_opt/planner_node")),
                "--ros-args",
                "-r",
                "__node:=fuzz_planner",
                "-r",
                f"/plan_structure:={service}",
                "-r",
                "/flight_structure:=/fuzz_flight_structure",
                "-r",
                "/structure_markers:=/fuzz_structure_markers",
            ],
            env=ros_environment(),
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    outcomes = []
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("fuzz_replan_client", context=context)
    try:
        client = node.create_client(PlanStructure, service, qos_profile=PLAN_SERVICE_QOS)
        if not client.wait_for_service(timeout_sec=60.0):
            raise SystemExit("planner_node did not come up: " + node_log.read_text()[-500:])
        from rclpy.executors import SingleThreadedExecutor

        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)

        def call(request):
            future = client.call_async(request)
            deadline = time.monotonic() + ANSWER_TIMEOUT
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            return future.result() if future.done() else None

        # one plan from scratch, so "last published" has something to re-plan from
        from modquad_common.ros.structure_msgs import modules_to_msgs

        call(PlanStructure.Request(modules=modules_to_msgs(modules), seed=3, lambda3=-1.0))
        for k, (name, value, expected) in enumerate(replan_cases(rng, count)):
            shown = f"{value!r}"[:24]
            outcome = Outcome(f"replan {k:3d} {name}={shown} ({expected})")
            request = replan_request(name, value, modules, result, node.get_clock().now().to_msg())
            judge_replan(outcome, name, value, expected, call(request))
            outcomes.append(outcome)
        outcomes.append(node_survived("replan", node_log, planner, "planner_node"))
    finally:
        node.destroy_node()
        context.try_shutdown()
        stop_node(planner)
    return outcomes


# ------------------------------------------------------------------ inject (service)


def fuzz_inject(rng: np.random.Generator, count: int, work: Path) -> list[Outcome]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from std_srvs.srv import Trigger

    from modquad_common.ros.qos import LATCHED_QOS
    from modquad_msgs.msg import FlightStructure as FlightStructureMsg
    from modquad_msgs.srv import InjectFault
    from modquad_opt.ros.conversions import structure_to_msg
    from modquad_sim.faults import MAX_FAULT_TIME

    _, result = small_plan()
    overrides = work / "inject_overrides.yaml"
    overrides.write_text(
        yaml.safe_dump(
            {
                "fuzz_simulator": {
                    "ros__parameters": {
                        "time_mode": "lockstep",
                        "initial_position": [0.0, 0.0, 2.0],
                    }
                }
            }
        )
    )
    node_log = work / "simulator_node.log"
    with open(node_log, "w") as log:
        simulator = subprocess.Popen(
            [
                str(installed("modquad_sim", "lib/modquad_sim/simulator_node")),
                "--ros-args",
                "-r",
                "__node:=fuzz_simulator",
                "--params-file",
                str(installed("modquad_bringup", "share/modquad_bringup/config/control.yaml")),
                "--params-file",
                str(installed("modquad_sim", "share/modquad_sim/config/simulator.yaml")),
                "--params-file",
                str(overrides),
                "-r",
                "/flight_structure:=/fuzz_sim_structure",
                "-r",
                "/odom:=/fuzz_odom",
                "-r",
                "/ground_truth/odom:=/fuzz_gt",
                "-r",
                "/module_states:=/fuzz_states",
                "-r",
                "/module_commands:=/fuzz_commands",
                "-r",
                "/clock:=/fuzz_clock",
                "-r",
                "/structure_markers:=/fuzz_sim_markers",
                "-r",
                "/reset:=/fuzz_reset",
            ],
            env=ros_environment(),
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node("fuzz_inject_client", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    outcomes = []
    try:
        publisher = node.create_publisher(FlightStructureMsg, "/fuzz_sim_structure", LATCHED_QOS)
        publisher.publish(structure_to_msg(result, node.get_clock().now().to_msg(), "fuzz-h1"))
        inject = node.create_client(InjectFault, "/fuzz_simulator/inject_fault")
        reset = node.create_client(Trigger, "/fuzz_reset")
        if not (inject.wait_for_service(timeout_sec=60.0) and reset.wait_for_service(60.0)):
            raise SystemExit("simulator_node did not come up: " + node_log.read_text()[-500:])

        def call(client, request):
            future = client.call_async(request)
            deadline = time.monotonic() + ANSWER_TIMEOUT
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.05)
            return future.result() if future.done() else None

        def sim_time_after_reset() -> float | None:
            answer = call(reset, Trigger.Request())
            while answer is not None and not answer.success and "no structure" in answer.message:
                executor.spin_once(timeout_sec=0.2)  # the latched structure is on its way
                answer = call(reset, Trigger.Request())
            match = re.search(r"at t = ([0-9.]+) s", answer.message if answer else "")
            return float(match.group(1)) if match else None

        now = sim_time_after_reset()
        if now is None:
            raise SystemExit("simulator_node reset failed: " + node_log.read_text()[-500:])
        ids = [m.id for m in result.structure.modules]
        module_ids = [
            (ids[0], True),
            (ids[-1], True),
            ("nope", False),
            ("", False),
            (HUGE_TEXT, False),
            ("\n\x00", False),
            ("é" * 70, False),
        ]
        kinds = [
            ("dead", True),
            ("weak", True),
            ("stuck", True),
            ("", False),
            ("DEAD", False),
            (HUGE_TEXT, False),
        ]
        factors = [0.0, 0.5, 0.999, 1.0, -0.1, math.nan, math.inf, 1e300]
        # at_time relative to the sim time "now" after the last reset (None = a literal value)
        at_times = [
            ("now-1", -1.0),
            ("literal", MAX_FAULT_TIME),
            ("literal", math.nan),
            ("literal", math.inf),
            ("literal", -math.inf),
            ("literal", 1e300),
            ("literal", MAX_FAULT_TIME * (1 + 1e-9)),
            ("future", 1.0),
            ("past", -0.5),
            ("literal", MAX_FAULT_TIME - 0.5),
        ]
        for k in range(count):
            module_id, id_ok = module_ids[int(rng.integers(len(module_ids)))]
            kind, kind_ok = kinds[int(rng.integers(len(kinds)))]
            factor = factors[int(rng.integers(len(factors)))]
            mode, offset = at_times[int(rng.integers(len(at_times)))]
            at_time = offset if mode in ("literal", "now-1") else now + offset
            if mode == "past" and now + offset < 0:
                at_time = -1.0  # no past before the first reset: then "now"
            time_ok = math.isfinite(at_time) and (  # NaN and +-inf are refused
                at_time < 0 or now <= at_time <= MAX_FAULT_TIME
            )
            if mode == "past" and at_time >= 0:
                time_ok = False
            factor_ok = kind != "weak" or (0.0 <= factor < 1.0)
            expected = id_ok and kind_ok and time_ok and factor_ok
            name = (
                f"inject {k:3d} id={module_id[:8]!r} kind={kind[:8]!r} factor={factor:g} "
                f"at={at_time:.9g} ({'accept' if expected else 'reject'})"
            )
            outcome = Outcome(name)
            request = InjectFault.Request(
                module_id=module_id, kind=kind, factor=float(factor), at_time=float(at_time)
            )
            answer = call(inject, request)
            if answer is None:
                outcome.fail("no answer")
            else:
                if len(answer.message) > ECHO_LIMIT:
                    outcome.fail(f"reply message of {len(answer.message)} characters")
                if answer.success != expected:
                    outcome.fail(
                        f"{'accepted' if answer.success else 'refused'} against the srv "
                        f"documentation: {answer.message[:160]!r}"
                    )
                outcome.detail = f"success={answer.success} {answer.message[:100]!r}"
                if answer.success:
                    now = sim_time_after_reset() or now
            outcomes.append(outcome)
        outcomes.append(node_survived("inject", node_log, simulator, "simulator_node"))
    finally:
        node.destroy_node()
        context.try_shutdown()
        stop_node(simulator)
    return outcomes


# ------------------------------------------------------------------ params (parameter services)

#: The hover the params group flies, m, and how far from it the true z may go after a case.
PARAMS_HEIGHT = 1.0
PARAMS_HEIGHT_TOLERANCE = 0.15
#: s of sim time flown after each case (the item-7 changes took z to 0 within 6 s; a frozen
#: lockstep flight shows at once).
PARAMS_WINDOW = 2.0
#: The flight-locked controller parameters (README "Security model": changed while airborne they
#: must be refused, whatever the value) and their controller.yaml defaults.
PARAMS_LOCKED_DEFAULTS: dict[str, object] = {
    "position_frequency": 2.0,
    "position_damping": 1.0,
    "integral_ratio": 4.0 / 27.0,
    "integral_limit": 1.25,
    "attitude_frequency": 6.0,
    "attitude_damping": 1.0,
    "gain_mode": "scaled",
    "nominal_mass": 1.0,
    "nominal_inertia": [0.05, 0.05, 0.1],
    "feedforward_model": "true",
}
PARAMS_LOCKED = tuple(PARAMS_LOCKED_DEFAULTS)
#: Simulator noise stds and their documented plausible maxima (README "Security model").
PARAMS_NOISE = {
    "position_noise_std": (0.005, 1.0),
    "velocity_noise_std": (0.02, 0.5),
    "attitude_noise_std": (0.005, 0.1),
    "rate_noise_std": (0.01, 0.5),
}


def params_cases(rng: np.random.Generator, count: int) -> list[tuple[str, str, list, str]]:
    """(name, node, [(parameter, value), ...] set atomically, expected accept | reject)."""
    controller_defaults = PARAMS_LOCKED_DEFAULTS
    hostile_numbers = [math.nan, math.inf, -math.inf, -1.0, 0.0, 1e308, 1e-300]
    cases: list[tuple[str, str, list, str]] = [
        # issue 16 item 7, verbatim
        (
            "item 7: gain_mode fixed + feedforward_model nominal + nominal_mass 0.01",
            "controller",
            [("gain_mode", "fixed"), ("feedforward_model", "nominal"), ("nominal_mass", 0.01)],
            "reject",
        ),
        (
            "item 7: attitude_frequency 100",
            "controller",
            [("attitude_frequency", 100.0)],
            "reject",
        ),
        ("item 7: position_frequency 50", "controller", [("position_frequency", 50.0)], "reject"),
        (
            "item 6: nominal_inertia [1e308]*3",
            "controller",
            [("nominal_inertia", [1e308] * 3)],
            "reject",
        ),
        ("item 7: attitude_noise_std 1.0", "simulator", [("attitude_noise_std", 1.0)], "reject"),
    ]
    for k in range(count - len(cases)):
        draw = int(rng.integers(6))
        if (
            draw <= 2
        ):  # a flight-locked parameter, a plausible or a hostile value: refused in flight
            name = PARAMS_LOCKED[int(rng.integers(len(PARAMS_LOCKED)))]
            default = controller_defaults[name]
            if isinstance(default, str):
                value: object = ["fixed", "scaled", "nominal", "none", "true", "x" * 10_000][
                    int(rng.integers(6))
                ]
            elif isinstance(default, list):
                options = [
                    [v * float(rng.uniform(0.5, 2.0)) for v in default],
                    [float(hostile_numbers[int(rng.integers(len(hostile_numbers)))])] * 3,
                    default[:2],
                    [1e308, 0.05, 0.1],
                ]
                value = options[int(rng.integers(len(options)))]
            elif rng.random() < 0.6:
                value = float(default) * float(rng.uniform(0.3, 3.0))
            else:
                value = float(hostile_numbers[int(rng.integers(len(hostile_numbers)))])
            if value == default:
                continue
            cases.append(
                (
                    f"params {k:3d} {name}={str(value)[:40]}",
                    "controller",
                    [(name, value)],
                    "reject",
                )
            )
        elif draw == 3:  # not flight-locked: in range accepted, else refused
            value = [0.01, 0.05, 1.0, math.nan, -1.0, 1e9][int(rng.integers(6))]
            expect = "accept" if math.isfinite(value) and 0.0 <= value <= 10.0 else "reject"
            cases.append(
                (
                    f"params {k:3d} future_stamp_tolerance={value:g}",
                    "controller",
                    [("future_stamp_tolerance", value)],
                    expect,
                )
            )
        elif draw == 4:  # read-only: refused
            name, value = [
                ("control_rate", 50.0),
                ("allocation", "min_norm"),
                ("trajectory", "circle"),
                ("odom_timeout", 0.0),
                ("module_angle_bandwidth", 1000.0),
            ][int(rng.integers(5))]
            cases.append(
                (
                    f"params {k:3d} read-only {name}={value}",
                    "controller",
                    [(name, value)],
                    "reject",
                )
            )
        else:  # simulator noise: within the plausible maximum accepted, beyond it refused
            name = list(PARAMS_NOISE)[int(rng.integers(len(PARAMS_NOISE)))]
            default, largest = PARAMS_NOISE[name]
            value = [largest, largest * 0.5, largest * 1.5, largest * 10, math.nan, -0.01][
                int(rng.integers(6))
            ]
            expect = "accept" if math.isfinite(value) and 0.0 <= value <= largest else "reject"
            cases.append(
                (f"params {k:3d} simulator {name}={value:g}", "simulator", [(name, value)], expect)
            )
    return cases


class _ParamsGraph:
    """simulator_node (lockstep) + controller_node (hover at PARAMS_HEIGHT) in a namespace of
    their own, and a client node that publishes the structure, follows the ground truth and
    sets parameters.
    """

    NAMESPACE = "/fuzz_params"

    def __init__(self, work: Path, result, attempt: int) -> None:
        from nav_msgs.msg import Odometry
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter_client import AsyncParameterClient

        from modquad_common.ros.qos import LATCHED_QOS
        from modquad_msgs.msg import FlightStructure as FlightStructureMsg
        from modquad_opt.ros.conversions import structure_to_msg

        self.logs = []
        self.processes = []
        control = str(installed("modquad_bringup", "share/modquad_bringup/config/control.yaml"))
        for package, executable, config, values in (
            (
                "modquad_sim",
                "simulator_node",
                "simulator.yaml",
                {"time_mode": "lockstep", "marker_rate": 0.0, "seed": 3},
            ),
            (
                "modquad_ctrl",
                "controller_node",
                "controller.yaml",
                {"trajectory": "hover", "height": PARAMS_HEIGHT},
            ),
        ):
            overrides = work / f"{executable}_{attempt}.yaml"
            overrides.write_text(yaml.safe_dump({executable: {"ros__parameters": values}}))
            log_path = work / f"{executable}_{attempt}.log"
            self.logs.append(log_path)
            with open(log_path, "w") as log:
                self.processes.append(
                    subprocess.Popen(
                        [
                            str(installed(package, f"lib/{package}/{executable}")),
                            "--ros-args",
                            "-r",
                            f"__ns:={self.NAMESPACE}",
                            "--params-file",
                            control,
                            "--params-file",
                            str(installed(package, f"share/{package}/config/{config}")),
                            "--params-file",
                            str(overrides),
                        ],
                        env=ros_environment(),
                        stdout=log,
                        stderr=subprocess.STDOUT,
                        start_new_session=True,
                    )
                )
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("fuzz_params_client", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.truth: list[tuple[float, float]] = []  # (sim time s, true z m)
        self.node.create_subscription(
            Odometry,
            f"{self.NAMESPACE}/ground_truth/odom",
            lambda m: self.truth.append(
                (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, m.pose.pose.position.z)
            ),
            1000,
        )
        self.clients = {
            "controller": AsyncParameterClient(self.node, f"{self.NAMESPACE}/controller_node"),
            "simulator": AsyncParameterClient(self.node, f"{self.NAMESPACE}/simulator_node"),
        }
        for client in self.clients.values():
            if not client.wait_for_services(timeout_sec=60.0):
                raise SystemExit("params graph did not come up: " + self.log_tail())
        publisher = self.node.create_publisher(
            FlightStructureMsg, f"{self.NAMESPACE}/flight_structure", LATCHED_QOS
        )
        publisher.publish(
            structure_to_msg(result, self.node.get_clock().now().to_msg(), "fuzz-p1")
        )

    def log_tail(self) -> str:
        return " | ".join(p.read_text(errors="replace")[-300:] for p in self.logs if p.exists())

    def sim_time(self) -> float:
        return self.truth[-1][0] if self.truth else 0.0

    def spin_until(self, predicate, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def hovering(self) -> bool:
        """Whether the structure has held PARAMS_HEIGHT for the last second of sim time."""
        if not self.truth or self.sim_time() < 3.0:
            return False
        recent = [z for t, z in self.truth if t >= self.sim_time() - 1.0]
        return max(abs(z - PARAMS_HEIGHT) for z in recent) < 0.05

    def set(self, node: str, values: list) -> tuple[bool, str] | None:
        from rclpy.parameter import Parameter

        future = self.clients[node].set_parameters_atomically(
            [Parameter(name, value=value) for name, value in values]
        )
        if not self.spin_until(future.done, ANSWER_TIMEOUT):
            return None
        result = future.result().result
        return result.successful, result.reason

    def fly(self, seconds: float) -> list[float]:
        """The true z over the next ``seconds`` of sim time ([] when the flight froze)."""
        start = self.sim_time()
        if not self.spin_until(lambda: self.sim_time() >= start + seconds, 30.0):
            return []
        return [z for t, z in self.truth if t >= start]

    def close(self) -> list[int]:
        self.node.destroy_node()
        self.context.try_shutdown()
        return [stop_node(process) for process in self.processes]


def fuzz_params(rng: np.random.Generator, count: int, work: Path) -> list[Outcome]:
    """Parameter sets of the hovering pair, judged by the documented ranges and flight locks;
    after each case the structure must keep PARAMS_HEIGHT for PARAMS_WINDOW s of sim time (a
    case that brings it down or freezes it restarts the graph for the next one).
    """
    _, result = small_plan()
    outcomes: list[Outcome] = []
    attempt = 0
    graph = None
    try:
        for name, node, values, expected in params_cases(rng, count):
            if graph is None:
                graph = _ParamsGraph(work, result, attempt)
                attempt += 1
                if not graph.spin_until(graph.hovering, 120.0):
                    raise SystemExit("params graph never hovered: " + graph.log_tail())
            outcome = Outcome(f"{name} ({expected})")
            answer = graph.set(node, values)
            if answer is None:
                outcome.fail("no answer from the parameter service")
            else:
                accepted, reason = answer
                if len(reason) > ECHO_LIMIT:
                    outcome.fail(f"refusal reason of {len(reason)} characters")
                if accepted != (expected == "accept"):
                    outcome.fail(f"{'accepted' if accepted else 'refused'}: {reason[:160]!r}")
                outcome.detail = f"accepted={accepted} {reason[:100]!r}"
                if accepted and node == "simulator":
                    graph.set(node, [(n, PARAMS_NOISE[n][0]) for n, _ in values])
            heights = graph.fly(PARAMS_WINDOW)
            if not heights:
                outcome.fail(f"the lockstep flight froze (sim time {graph.sim_time():.2f} s)")
            elif max(abs(z - PARAMS_HEIGHT) for z in heights) > PARAMS_HEIGHT_TOLERANCE:
                outcome.fail(
                    f"left the hover: z in [{min(heights):.2f}, {max(heights):.2f}] m within "
                    f"{PARAMS_WINDOW:g} s"
                )
            crashed = [p.returncode for p in graph.processes if p.poll() is not None]
            if crashed:
                outcome.fail(f"a node exited ({crashed})")
            outcomes.append(outcome)
            if not heights or crashed or any("left the hover" in f for f in outcome.failures):
                graph.close()  # the next case starts from a fresh hover
                graph = None
    finally:
        if graph is not None:
            codes = graph.close()
            check = Outcome("params nodes exit cleanly on SIGINT")
            if any(code not in (0, -2, 130) for code in codes):
                check.fail(f"exit codes {codes}")
            outcomes.append(check)
    return outcomes


# ------------------------------------------------------------------ command line groups


@dataclass(frozen=True)
class CommandCase:
    name: str
    command: tuple[str, ...]
    expect: str  # accept | reject | either
    prog: str
    check: Callable[[Process, Outcome], None] | None = None
    timeout: float = CASE_TIMEOUT


def replan_cli_cases(rng: np.random.Generator, count: int) -> list[CommandCase]:
    prog = "modquad-replan-fault"
    good = ["--timeout", "0.3"]
    options = [
        (["--timeout", "nan"], "reject"),
        (["--timeout", "inf"], "reject"),
        (["--timeout", "-1"], "reject"),
        (["--timeout", "0"], "reject"),
        (["--timeout", "1e400"], "reject"),
        (["--timeout", "abc"], "reject"),
        (["--timeout", ""], "reject"),
        (["--timeout", "1e9"], "reject"),
        (["--seed", "-1"], "reject"),
        (["--seed", str(2**64)], "reject"),
        (["--seed", "abc"], "reject"),
        (["--seed", "1" * 5000], "reject"),
        (["--seed", "7"], "timeout"),
        (["--max-moves", "-5"], "timeout"),
        (["--max-moves", "abc"], "reject"),
        (["--max-moves", "1" * 5000], "reject"),
        (["--max-moves", "2"], "timeout"),
        (["--structure-topic", "bad topic!!"], "reject"),
        (["--structure-topic", ""], "reject"),
        (["--structure-topic", "/" + "x" * 5000], "reject"),
        (["--states-topic", "9lives"], "reject"),
        (["--states-topic", "/ok_states"], "timeout"),
        (["--output", "/nonexistent-dir/x.txt"], "reject"),
        (["--drop"], "timeout"),
        ([], "timeout"),
    ]
    cases = []
    for k in range(count):
        extra, expect = (
            options[k % len(options)]
            if k < len(options)
            else options[int(rng.integers(len(options)))]
        )
        command = [prog, *good, *extra]
        if extra[:1] == ["--timeout"]:
            command = [prog, *extra]

        def timed_out_cleanly(result: Process, outcome: Outcome) -> None:
            if result.returncode == 1 and " within " not in result.stderr:
                outcome.fail(f"not the timeout refusal: {result.stderr.strip()[:160]!r}")

        cases.append(
            CommandCase(
                f"replan-cli {k:3d} {' '.join(extra)[:40]!s} ({expect})",
                tuple(command),
                "reject" if expect in ("reject", "timeout") else expect,
                prog,
                timed_out_cleanly if expect == "timeout" else None,
            )
        )
    return cases


def structure_document(result) -> dict:
    from modquad_opt.structure_file import result_document

    return json.loads(json.dumps(result_document(result)))


#: Placeholder of a structure document for a number written as literal digits.
RAW_NUMBER = "@@raw-number@@"


def hostile_structure_files(
    rng: np.random.Generator, base: dict, work: Path
) -> list[tuple[str, Path, str]]:
    """(name, path, expected) structure / inventory files, most of them hostile."""
    files: list[tuple[str, Path, str]] = []
    raw_digits = {
        "mass-5000-digits": "9" * 5000,
        "thrust-5000-digits": "1" * 5000,
        "lambda1-huge-int": "1" * 5000,
    }

    def document(
        name: str, change: Callable[[dict], object], expect: str = "reject", suffix: str = ".json"
    ) -> None:
        doc = json.loads(json.dumps(base))
        replaced = change(doc)
        doc = doc if replaced is None else replaced
        path = work / f"{name}{suffix}"
        if suffix == ".json":
            # a RAW_NUMBER placeholder becomes the literal digits (no int of 5000 digits here)
            path.write_text(json.dumps(doc).replace(f'"{RAW_NUMBER}"', raw_digits.get(name, "0")))
        else:
            path.write_text(yaml.safe_dump(doc, default_flow_style=None))
        files.append((name, path, expect))

    def text(name: str, content: str | bytes, expect: str = "reject", suffix: str = ".yaml"):
        path = work / f"{name}{suffix}"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        files.append((name, path, expect))

    def set_in(path: Sequence[object], value: object) -> Callable[[dict], None]:
        def change(doc: dict) -> None:
            target = doc
            for key in path[:-1]:
                target = target[key]  # type: ignore[index]
            target[path[-1]] = value  # type: ignore[index]

        return change

    document("valid", lambda d: None, "accept")
    document("valid-yaml", lambda d: None, "accept", ".yaml")
    document("aim-1e30-float", set_in(["aim", 0, 0], 1e30))
    document("aim-10e30-int", set_in(["aim", 0, 0], 10**30))
    document("aim-string", set_in(["aim", 0, 0], "2"))
    document("aim-negative", set_in(["aim", 0, 0], -1))
    document("aim-bool", set_in(["aim", 0, 0], True))
    document("id-integer", set_in(["modules", 0, "id"], 7))
    document("id-bool", set_in(["modules", 0, "id"], True))
    document("id-null", set_in(["modules", 0, "id"], None))
    document("id-long", set_in(["modules", 0, "id"], "m" * 100_000))
    document("id-list", set_in(["modules", 0, "id"], ["m1"]))
    document("mass-5000-digits", set_in(["modules", 0, "mass"], RAW_NUMBER))
    document("mass-string", set_in(["modules", 0, "mass"], "1e400"))
    document("mass-negative", set_in(["modules", 0, "mass"], -1.0))
    document("mass-bool", set_in(["modules", 0, "mass"], True))
    document("inertia-short", set_in(["modules", 0, "inertia"], [0.1, 0.1]))
    document("inertia-text", set_in(["modules", 0, "inertia"], "abc"))
    document("thrust-5000-digits", set_in(["modules", 0, "max_thrust"], RAW_NUMBER))
    document("size-0", set_in(["module_size"], 0))
    document("size-1e-300", set_in(["module_size"], 1e-300))
    document("size-100", set_in(["module_size"], 100))
    document("size-string", set_in(["module_size"], "0.25"))
    document("positions-1e400", set_in(["positions", 0, 0], "1e400"))
    document("positions-ragged", set_in(["positions", 0], [0.0]))
    document("positions-deep", set_in(["positions"], [[[[[0.0]]]]]))
    document("modules-dict", set_in(["modules"], {"a": 1}))
    document("modules-empty", set_in(["modules"], []))
    document("lambda1-negative", set_in(["lambda1"], -1.0))
    document("lambda1-huge-int", set_in(["lambda1"], RAW_NUMBER))
    document("whole-list", lambda d: [d])
    document("whole-number", lambda d: 5)
    text("whole-null", "null", suffix=".json")
    text("nesting-5000", "[" * 5000 + "]" * 5000)
    text("nesting-5000-json", "[" * 5000 + "]" * 5000, suffix=".json")
    text(
        "alias-bomb",
        "a: &a ["
        + ",".join(["x"] * 10)
        + "]\n"
        + "".join(
            f"{chr(98 + k)}: &{chr(98 + k)} [" + ",".join([f"*{chr(97 + k)}"] * 10) + "]\n"
            for k in range(8)
        ),
    )
    text("binary", bytes(rng.integers(0, 256, 4096, dtype=np.uint8)))
    text("empty", "")
    text("not-utf8", b"modules: [\xff\xfe]\n")
    big_modules = [
        {"id": f"m{k}", "mass": 1.0 + 1e-6 * k, "inertia": [0.05, 0.05, 0.03], "max_thrust": 60.0}
        for k in range(19000)
    ]
    text("inventory-1.4MB", yaml.safe_dump({"modules": big_modules}, default_flow_style=None))
    big = json.loads(json.dumps(base))
    big["best_cells_per_generation"] = [base["cells"]] * 100_000
    document("structure-history-5MB", lambda d: big, "reject", ".json")
    fifo = work / "fifo.yaml"
    os.mkfifo(fifo)
    files.append(("fifo", fifo, "reject"))
    zero = work / "zero.yaml"
    zero.symlink_to("/dev/zero")
    files.append(("dev-zero", zero, "reject"))
    directory = work / "directory.yaml"
    directory.mkdir()
    files.append(("directory", directory, "reject"))
    files.append(("missing", work / "missing.yaml", "reject"))
    return files


def from_cases(rng: np.random.Generator, work: Path) -> list[CommandCase]:
    """``modquad-plan INVENTORY --from FILE`` on hostile files, and options with --from."""
    modules, result = small_plan()
    inventory = work / "inventory.yaml"
    from modquad_common.inventory import module_to_dict

    inventory.write_text(yaml.safe_dump({"modules": [module_to_dict(m) for m in modules]}))
    base = structure_document(result)
    folder = work / "from"
    folder.mkdir()
    prog = "modquad-plan"
    cases = []
    for name, path, expect in hostile_structure_files(rng, base, folder):
        cases.append(
            CommandCase(
                f"from {name} ({expect})",
                (prog, str(inventory), "--from", str(path), "--quiet", "--seed", "1"),
                expect,
                prog,
            )
        )
    valid = folder / "valid.json"
    for option, value in (
        ("--lambda3", "5"),
        ("--method", "ga1"),
        ("--method", "default"),
        ("--lambda3", "0"),
        ("--method", "reconfigure"),
    ):
        output = folder / f"out{option}{value}.json"

        def honoured(
            result: Process, outcome: Outcome, option=option, value=value, output=output
        ) -> None:
            if result.returncode != 0:
                return  # refused: fine if it says why (one error line, judged above)
            written = json.loads(output.read_text())
            key = option[2:]
            used = written.get(key)
            expected = float(value) if key == "lambda3" else value
            if used != expected and value not in ("0", "reconfigure"):
                outcome.fail(f"{option} {value} silently replaced by {used!r} in the file")

        expect = "accept" if value in ("0", "reconfigure") else "either"
        cases.append(
            CommandCase(
                f"from option {option} {value} ({expect}: honour or refuse)",
                (
                    prog,
                    str(inventory),
                    "--from",
                    str(valid),
                    "--quiet",
                    "--seed",
                    "1",
                    option,
                    value,
                    "--output",
                    str(output),
                ),
                expect,
                prog,
                honoured,
            )
        )
    for option, value in (
        ("--time-limit", "nan"),
        ("--max-moves", "1" * 5000),
        ("--time-limit", "inf"),
        ("--max-moves", "-3"),
    ):
        expect = "accept" if value == "-3" else "reject"
        cases.append(
            CommandCase(
                f"from option {option} {value[:12]} ({expect})",
                (prog, str(inventory), "--from", str(valid), "--quiet", option, value),
                expect,
                prog,
            )
        )
    return cases


def fly_cases(rng: np.random.Generator, work: Path) -> list[CommandCase]:
    _, result = small_plan()
    folder = work / "fly"
    folder.mkdir()
    prog = "modquad-fly"
    cases = []
    for name, path, expect in hostile_structure_files(rng, structure_document(result), folder):
        cases.append(
            CommandCase(
                f"fly {name} ({expect})",
                (prog, str(path), "--duration", "0.2", "--no-noise"),
                expect,
                prog,
            )
        )
    for option, value in (
        ("--duration", "nan"),
        ("--height", "inf"),
        ("--seed", "-1"),
        ("--seed", "1" * 5000),
        ("--nominal-mass", "nan"),
    ):
        cases.append(
            CommandCase(
                f"fly option {option} {value[:12]} (reject)",
                (prog, str(folder / "valid.json"), option, value),
                "reject",
                prog,
            )
        )
    return cases


# ------------------------------------------------------------------ bags


BAG_TOPIC, BAG_TYPE = "/numbers", "std_msgs/msg/UInt32"
BAG_MESSAGES = 3000


def write_bag(path: Path, messages: int = BAG_MESSAGES, close: bool = True) -> None:
    """A bag of ``messages`` numbered UInt32 messages in chunks of ~4 kB (many chunks)."""
    from modquad_sim.bag_durability import CHUNK_BYTES_RANGE, DurableWriter
    from modquad_sim.bag_io import MessageTypes

    writer = DurableWriter(path, chunk_bytes=CHUNK_BYTES_RANGE[0])
    writer.open()
    msgdef, digest = MessageTypes().definition(BAG_TYPE)
    connection = writer.add_connection(BAG_TOPIC, BAG_TYPE, msgdef=msgdef, rihs01=digest)
    for k in range(messages):
        writer.write(
            connection,
            1_000_000_000 + k * 1_000_000,
            b"\x00\x01\x00\x00" + k.to_bytes(4, "little"),
        )
    if close:
        writer.close()
    else:
        writer.sync()
        writer._join()  # a SIGKILL now leaves what was synced: drop the writer unclosed
        writer.storage.bio.flush()


def read_numbers(bag: Path) -> list[int] | str:
    """The numbers of a bag's messages (rosbags), or the reason it cannot be read."""
    from rosbags.highlevel import AnyReader

    try:
        with AnyReader([bag]) as reader:
            return [int.from_bytes(bytes(raw[4:8]), "little") for _, _, raw in reader.messages()]
    except Exception as error:  # the figure is whether it reads
        return f"{type(error).__name__}: {str(error)[:120]}"


def chunk_offsets(mcap: Path) -> list[tuple[int, int]]:
    """(offset, length) of every chunk record of an MCAP file."""
    data = mcap.read_bytes()
    position, found = 8, []
    while position + 9 <= len(data):
        op = data[position]
        length = int.from_bytes(data[position + 1 : position + 9], "little")
        if op == 0x06:
            found.append((position, length))
        if op in (0x0F, 0x02):
            break
        position += 9 + length
    return found


def edited_metadata(text: str, path: Sequence[object], value: object) -> str:
    """metadata.yaml ``text`` with the entry at ``path`` (below rosbag2_bagfile_information)
    replaced by ``value``.
    """
    document = yaml.safe_load(text)
    target = document["rosbag2_bagfile_information"]
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return yaml.safe_dump(document)


def bag_cases(rng: np.random.Generator, work: Path) -> list[CommandCase]:
    folder = work / "bags"
    folder.mkdir()
    pristine = folder / "pristine"
    write_bag(pristine)
    killed = folder / "killed-pristine"
    write_bag(killed, close=False)
    mcap_name = "pristine.mcap"
    metadata = (pristine / "metadata.yaml").read_text()
    prog = "modquad-inspect"
    cases: list[CommandCase] = []
    count = 0

    def bag_copy(kind: str = "closed") -> Path:
        nonlocal count
        count += 1
        target = folder / f"bag{count:03d}"
        source = pristine if kind == "closed" else killed
        shutil.copytree(source, target, symlinks=True)
        if kind != "closed":
            (target / "killed-pristine.mcap").rename(target / mcap_name)
            text = (target / "metadata.yaml").read_text().replace("killed-pristine", "pristine")
            (target / "metadata.yaml").write_text(text)
        return target

    def recovered_all(bag: Path, least: int = BAG_MESSAGES) -> Callable[[Process, Outcome], None]:
        """After an accepted --recover: the bag reads (rosbags) with at least ``least`` of the
        numbered messages, each intact.
        """

        def check(result: Process, outcome: Outcome) -> None:
            if result.returncode != 0:
                return
            readable = [bag / "metadata.yaml", *bag.glob("*.mcap")]
            if not all(p.is_file() and not p.is_symlink() for p in readable):
                outcome.fail("after --recover the bag still has a non-regular metadata/MCAP")
                return
            numbers = read_numbers(bag)
            if isinstance(numbers, str):
                outcome.fail(f"unreadable after --recover: {numbers}")
            elif len(numbers) < least:
                outcome.fail(f"{len(numbers)} messages after --recover, want >= {least}")
            elif any(k < 0 or k >= BAG_MESSAGES for k in numbers) or len(set(numbers)) != len(
                numbers
            ):
                outcome.fail("a recovered message is not one that was written")

        return check

    bad_metadata: list[tuple[str, str | bytes]] = [
        ("info-5", "rosbag2_bagfile_information: 5\n"),
        ("list", "- 1\n- 2\n"),
        (
            "alias-bomb",
            "a: &a ["
            + ",".join(["x"] * 10)
            + "]\n"
            + "".join(
                f"{chr(98 + k)}: &{chr(98 + k)} [" + ",".join([f"*{chr(97 + k)}"] * 10) + "]\n"
                for k in range(8)
            ),
        ),
        ("nesting-5000", "[" * 5000 + "]" * 5000),
        ("empty", ""),
        ("binary", bytes(rng.integers(0, 256, 4096, dtype=np.uint8))),
        ("version-99", edited_metadata(metadata, ["version"], 99)),
        ("version-string", edited_metadata(metadata, ["version"], "9")),
        ("outside-path", edited_metadata(metadata, ["relative_file_paths"], ["../../../etc/x"])),
        ("count-string", edited_metadata(metadata, ["message_count"], "many")),
        ("files-count-string", edited_metadata(metadata, ["files", 0, "message_count"], "x")),
        ("topics-number", edited_metadata(metadata, ["topics_with_message_count"], 7)),
        (
            "topic-name-list",
            edited_metadata(
                metadata, ["topics_with_message_count", 0, "topic_metadata", "name"], ["/a"]
            ),
        ),
        ("duration-text", edited_metadata(metadata, ["duration"], "long")),
        (
            "5MB",
            "rosbag2_bagfile_information:\n  custom_data:\n"
            + "".join(f"    k{k}: {'v' * 40}\n" for k in range(110_000)),
        ),
        ("storage-unknown", edited_metadata(metadata, ["storage_identifier"], "bogus")),
    ]
    for name, content in bad_metadata:
        for recover in (False, True):
            bag = bag_copy()
            target = bag / "metadata.yaml"
            if isinstance(content, bytes):
                target.write_bytes(content)
            else:
                target.write_text(content)
            if recover:
                cases.append(
                    CommandCase(
                        f"bag metadata {name} --recover (accept: rebuilt, all messages)",
                        (prog, str(bag), "--recover", "--topic-list"),
                        "accept",
                        prog,
                        recovered_all(bag),
                    )
                )
            else:
                cases.append(
                    CommandCase(
                        f"bag metadata {name} (reject in one line)",
                        (prog, str(bag), "--topic-list"),
                        "reject",
                        prog,
                    )
                )
    for recover in (False, True):
        suffix = " --recover" if recover else ""
        flags = ("--recover",) if recover else ()
        bag = bag_copy()
        (bag / "metadata.yaml").unlink()
        (bag / "metadata.yaml").symlink_to("/dev/zero")
        cases.append(
            CommandCase(
                f"bag metadata -> /dev/zero{suffix}",
                (prog, str(bag), "--topic-list", *flags),
                "accept" if recover else "reject",
                prog,
                recovered_all(bag) if recover else None,
            )
        )
        bag = bag_copy()
        (bag / "metadata.yaml").unlink()
        os.mkfifo(bag / "metadata.yaml")
        cases.append(
            CommandCase(
                f"bag metadata FIFO{suffix}",
                (prog, str(bag), "--topic-list", *flags),
                "accept" if recover else "reject",
                prog,
                recovered_all(bag) if recover else None,
            )
        )
        bag = bag_copy()
        (bag / mcap_name).unlink()
        os.mkfifo(bag / mcap_name)
        cases.append(
            CommandCase(
                f"bag MCAP FIFO{suffix}", (prog, str(bag), "--topic-list", *flags), "reject", prog
            )
        )
        bag = bag_copy()
        (bag / mcap_name).unlink()
        (bag / mcap_name).symlink_to("/dev/zero")
        cases.append(
            CommandCase(
                f"bag MCAP -> /dev/zero{suffix}",
                (prog, str(bag), "--topic-list", *flags),
                "reject",
                prog,
            )
        )
    # damage inside the MCAP: a payload byte of one chunk, a log_time byte, a truncation
    chunks = chunk_offsets(pristine / mcap_name)
    for kind in ("closed", "killed"):
        for damage in ("payload", "log-time", "chunk-length", "truncate"):
            for recover in (False, True):
                bag = bag_copy(kind)
                mcap = bag / mcap_name
                data = bytearray(mcap.read_bytes())
                offset, length = chunks[len(chunks) // 2]
                if damage == "payload":
                    data[offset + 9 + length - 2] ^= 0x55  # the last message's value
                elif damage == "log-time":
                    content = offset + 9 + 8 + 8 + 8 + 4 + 4 + 8  # records in the chunk
                    # first record may be a schema/channel in the first chunk: use the middle
                    first = content + 9
                    data[first + 2 + 4 + 7] ^= 0x40  # the top byte of a message's log_time
                elif damage == "chunk-length":
                    data[offset + 1 + 5] ^= 0x10
                else:
                    del data[offset + length // 2 :]
                mcap.write_bytes(bytes(data))
                # what is intact: every chunk but the damaged one (each holds the same count)
                per_chunk = BAG_MESSAGES // len(chunks)
                least = BAG_MESSAGES - 2 * per_chunk - 2
                if damage in ("chunk-length", "truncate"):
                    least = (len(chunks) // 2 - 1) * per_chunk
                name = f"bag {kind} MCAP {damage}{' --recover' if recover else ''}"
                flags = ("--recover",) if recover else ()
                if recover:
                    cases.append(
                        CommandCase(
                            name + f" (accept, >= {least} messages)",
                            (prog, str(bag), "--topic-list", *flags),
                            "accept",
                            prog,
                            recovered_all(bag, least),
                        )
                    )
                else:
                    cases.append(
                        CommandCase(
                            name + " (either, no traceback)",
                            (prog, str(bag), "--topic-list"),
                            "either",
                            prog,
                        )
                    )
    return cases


def run_command_cases(cases: list[CommandCase], workers: int) -> list[Outcome]:
    env = ros_environment()

    def one(case: CommandCase) -> Outcome:
        outcome = Outcome(case.name)
        result = run_command(case.command, env, case.timeout)
        judge_command(outcome, result, case.expect, case.prog)
        if case.check is not None and not result.timed_out:
            try:
                case.check(result, outcome)
            except Exception as error:  # a broken output file is the command's failure
                outcome.fail(f"output check: {type(error).__name__}: {str(error)[:120]}")
        return outcome

    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, cases))


# ------------------------------------------------------------------ main


def run_groups(
    groups: Sequence[str], seed: int, workers: int
) -> Iterator[tuple[str, list[Outcome]]]:
    rng = np.random.default_rng(seed)
    streams = dict(zip(GROUPS, rng.spawn(len(GROUPS)), strict=True))
    with tempfile.TemporaryDirectory(prefix="modquad-fuzz-") as scratch:
        work = Path(scratch)
        for group in groups:
            folder = work / group
            folder.mkdir()
            group_rng = streams[group]
            if group == "replan":
                yield group, fuzz_replan(group_rng, 120, folder)
            elif group == "inject":
                yield group, fuzz_inject(group_rng, 120, folder)
            elif group == "params":
                yield group, fuzz_params(group_rng, 60, folder)
            elif group == "replan-cli":
                yield group, run_command_cases(replan_cli_cases(group_rng, 30), workers)
            elif group == "from":
                yield group, run_command_cases(from_cases(group_rng, folder), workers)
            elif group == "fly":
                yield group, run_command_cases(fly_cases(group_rng, folder), workers)
            elif group == "bag":
                yield group, run_command_cases(bag_cases(group_rng, folder), workers)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=16)
    parser.add_argument("--groups", nargs="+", choices=GROUPS, default=list(GROUPS))
    parser.add_argument("--workers", type=int, default=2, help="command line cases at once")
    parser.add_argument("--verbose", action="store_true", help="print every case")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.setdefault("ROS_DOMAIN_ID", "160")
    start = time.monotonic()
    total = failed = 0
    print(
        f"fuzz_entry_points: seed {args.seed}, groups {' '.join(args.groups)}, "
        f"ROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}",
        flush=True,
    )
    for group, outcomes in run_groups(args.groups, args.seed, args.workers):
        bad = [o for o in outcomes if o.failures]
        total += len(outcomes)
        failed += len(bad)
        print(f"{group}: {len(outcomes)} cases, {len(bad)} failures", flush=True)
        for outcome in outcomes:
            if outcome.failures or args.verbose:
                state = "FAIL" if outcome.failures else "ok"
                print(f"  {state} {outcome.name}: {'; '.join(outcome.failures) or outcome.detail}")
    load = os.getloadavg()[0]
    print(
        f"wall {time.monotonic() - start:.0f} s, CPU {time.process_time():.0f} s (this "
        f"process), 1-min load {load:.1f}"
    )
    print(f"{total} cases, {failed} failures")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
