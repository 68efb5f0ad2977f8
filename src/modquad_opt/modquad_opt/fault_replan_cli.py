"""``modquad-replan-fault``: when the simulator reports a dead module, re-plan from the flying
layout and print the reconfiguration plan.

    modquad-replan-fault [--drop] [--max-moves K] [--timeout S] [--output FILE.json]
                         [--plot FILE.png] [--structure-topic /flight_structure]
                         [--states-topic /module_states]

Waits (up to ``--timeout`` s) for the latched ``/flight_structure`` and for a
``/module_states`` message (modquad_msgs/ModuleStateArray) of that structure with a module whose
health is DEAD; then re-plans (``reconfigure``) with the dead modules passive (``--drop``: left
out) and prints the Pareto front and the docking sequence. The flight itself goes on with the
faulty structure (physical re-docking is not simulated). Exit status 0 on a plan, 1 when no
fault was reported in time or the re-plan failed (one-line reason), 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import os
import time
from typing import TYPE_CHECKING

import numpy as np

from modquad_common.cli_types import BoundedArgumentParser, float_in, int_in, seed_int
from modquad_common.errors import ModquadError
from modquad_common.limits import MAX_TIME_LIMIT, quote

from .cli import run_reporting_errors

if TYPE_CHECKING:
    from modquad_common.structure import FlightStructure

PROG = "modquad-replan-fault"


#: ``--timeout``: s to wait for the structure and a dead module, in (0, MAX_TIME_LIMIT].
timeout_seconds = float_in(0.0, MAX_TIME_LIMIT, low_open=True, unit="s")
#: ``--max-moves``: an int32 like the service's field; negative = unlimited.
max_moves_int = int_in(-(2**31), 2**31 - 1)
#: Longest topic name accepted, characters (DDS and rmw limit names to a few hundred).
MAX_TOPIC_CHARS = 200


def topic_name(text: str) -> str:
    """Argparse type: a valid ROS 2 topic name (absolute, or relative to the node's namespace)."""
    from rclpy.expand_topic_name import expand_topic_name
    from rclpy.validate_full_topic_name import validate_full_topic_name

    shown = quote(text)
    if not text or len(text) > MAX_TOPIC_CHARS:
        raise argparse.ArgumentTypeError(
            f"must be a topic name of 1 to {MAX_TOPIC_CHARS} characters, got {shown}"
        )
    try:
        validate_full_topic_name(expand_topic_name(text, "modquad_replan_fault", "/"))
    except Exception:  # rclpy's InvalidTopicNameException and friends: the name is invalid
        raise argparse.ArgumentTypeError(f"not a valid ROS 2 topic name: {shown}") from None
    return text


def build_parser() -> argparse.ArgumentParser:
    parser = BoundedArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--drop", action="store_true", help="drop the dead modules instead of carrying them"
    )
    parser.add_argument(
        "--max-moves",
        type=max_moves_int,
        default=-1,
        metavar="K",
        help="move at most K modules (-1 = unlimited)",
    )
    parser.add_argument(
        "--timeout",
        type=timeout_seconds,
        default=60.0,
        help=f"s to wait for the structure and a dead module, in (0, {MAX_TIME_LIMIT:g}]",
    )
    parser.add_argument(
        "--seed", type=seed_int, default=0, help="seed of the re-planner, in [0, 2^63)"
    )
    parser.add_argument(
        "--output", help="write the plan (structure file with its reconfiguration section)"
    )
    parser.add_argument("--plot", help="draw the layout and the docking-sequence strip")
    parser.add_argument("--structure-topic", type=topic_name, default="/flight_structure")
    parser.add_argument("--states-topic", type=topic_name, default="/module_states")
    return parser


def wait_for_dead_module(
    structure_topic: str, states_topic: str, timeout: float
) -> tuple[FlightStructure, tuple[str, ...]]:
    """(flying FlightStructure, dead ids) from the topics, or raise ModquadError on timeout."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions

    from modquad_common.ros.qos import LATCHED_QOS
    from modquad_common.ros.structure_msgs import structure_from_msg
    from modquad_msgs.msg import FlightStructure as FlightStructureMsg
    from modquad_msgs.msg import ModuleStateArray
    from modquad_opt.reconfigure.fault_replan import dead_module_ids

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("modquad_replan_fault", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    seen: dict = {}

    def on_structure(msg: FlightStructureMsg) -> None:
        seen["structure"] = (msg.structure_id, msg)

    def on_states(msg: ModuleStateArray) -> None:
        current = seen.get("structure")
        if current is None or msg.structure_id != current[0]:
            return
        if any(code == ModuleStateArray.DEAD for code in msg.health):
            seen["health"] = list(msg.health)

    node.create_subscription(FlightStructureMsg, structure_topic, on_structure, LATCHED_QOS)
    node.create_subscription(ModuleStateArray, states_topic, on_states, 10)
    deadline = time.monotonic() + timeout
    try:
        while "health" not in seen:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                if "structure" not in seen:
                    missing = f"no flight structure on {structure_topic}"
                else:
                    missing = f"no dead module on {states_topic}"
                raise ModquadError(f"{missing} within {timeout:g} s")
            executor.spin_once(timeout_sec=min(remaining, 0.1))
        structure = structure_from_msg(seen["structure"][1])
        return structure, dead_module_ids(structure, seen["health"], ModuleStateArray.DEAD)
    finally:
        executor.shutdown()
        node.destroy_node()
        context.try_shutdown()


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)

    def body() -> int:
        from modquad_opt.reconfigure.fault_replan import passive_inventories
        from modquad_opt.reconfigure.replan import reconfigure, ReconfigureSettings
        from modquad_opt.reconfigure.report import (
            plan_result,
            reconfiguration_document,
            reconfiguration_summary,
        )

        from .planner import PlannerSettings

        flying, dead = wait_for_dead_module(args.structure_topic, args.states_topic, args.timeout)
        print(
            f"dead module(s): {', '.join(dead)} of {flying.n}; re-planning with them "
            f"{'dropped' if args.drop else 'passive'}",
            flush=True,
        )
        current, modules = passive_inventories(flying, dead, args.drop)
        limit = None if args.max_moves < 0 else args.max_moves
        replan = reconfigure(
            current,
            modules,
            ReconfigureSettings(max_moves=limit),
            np.random.default_rng(args.seed),
        )
        result = plan_result(
            replan, PlannerSettings(module_size=current.module_size, seed=args.seed), args.seed
        )
        print(reconfiguration_summary(replan))
        if args.output:
            from .structure_file import save_result

            section = reconfiguration_document(replan)
            print(f"wrote {save_result(result, args.output, {'reconfiguration': section})}")
        if args.plot:
            from .plot import plot_result, plot_sequence

            print(f"wrote {plot_result(result, args.plot)}")
            root, ext = os.path.splitext(args.plot)
            strip = root + "_sequence" + (ext or ".png")
            print(f"wrote {plot_sequence(replan, strip)}")
        return 0

    return run_reporting_errors(PROG, body)


if __name__ == "__main__":
    raise SystemExit(main())
