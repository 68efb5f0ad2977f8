"""The rclpy executor that spins a modquad node (``spin_node``).

A single-threaded node runs on rclpy's ``EventsExecutor`` (``rclpy.experimental``, in the Jazzy
wheels since rclpy 7.1): the middleware pushes each ready message, timer or service request into
a queue that C++ drains in arrival order, instead of the ``SingleThreadedExecutor`` rebuilding a
wait set in Python and scanning every entity for each callback. Measured on the lockstep
simulator + controller pair (``benchmarks/bench_sim.py``) it is the larger part of the loop's
speed-up. Both run one callback at a time on the spinning thread, so a node's callbacks never
overlap and a node that pairs messages by stamp (the controller's /odom and /module_states)
sees the same sequence of messages under either: only the wall time between them changes.

``MODQUAD_EXECUTOR=single_threaded`` (environment) selects rclpy's classic executor instead, e.g.
to compare the two; a node with several threads (the planner's plans beside its services) always
gets a ``MultiThreadedExecutor``.
"""

from __future__ import annotations

import os

from rclpy.executors import Executor, MultiThreadedExecutor, SingleThreadedExecutor

from modquad_common.errors import ModquadError

#: Environment variable choosing the executor of the single-threaded nodes.
EXECUTOR_ENV = "MODQUAD_EXECUTOR"
#: Its values: "events" (rclpy.experimental.EventsExecutor) or "single_threaded".
EXECUTOR_CHOICES = ("events", "single_threaded")
DEFAULT_EXECUTOR = "events"


class ExecutorChoiceError(ModquadError):
    """MODQUAD_EXECUTOR names no executor of :data:`EXECUTOR_CHOICES`."""


def executor_choice(environ: dict[str, str] | None = None) -> str:
    """The executor MODQUAD_EXECUTOR asks for (unset or empty: :data:`DEFAULT_EXECUTOR`)."""
    value = (os.environ if environ is None else environ).get(EXECUTOR_ENV, "").strip()
    choice = value or DEFAULT_EXECUTOR
    if choice not in EXECUTOR_CHOICES:
        raise ExecutorChoiceError(
            f"{EXECUTOR_ENV}={value!r} is not one of {', '.join(EXECUTOR_CHOICES)}"
        )
    return choice


def make_executor(threads: int = 1, choice: str | None = None) -> Executor:
    """The executor for a node spun with ``threads`` threads (after ``rclpy.init``).

    ``threads`` > 1: a ``MultiThreadedExecutor``; else the ``choice`` (default:
    :func:`executor_choice`).
    """
    if threads > 1:
        return MultiThreadedExecutor(num_threads=threads)
    choice = choice or executor_choice()
    if choice == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


__all__ = [
    "DEFAULT_EXECUTOR",
    "EXECUTOR_CHOICES",
    "EXECUTOR_ENV",
    "ExecutorChoiceError",
    "executor_choice",
    "make_executor",
]
