"""The ``main()`` of every modquad node: spin until SIGINT / SIGTERM, then stop cleanly.

Own signal handlers instead of rclpy's: rclpy's handler shuts the context down under whatever
callback is running (a plan in a worker thread, a publish in the lockstep loop), which ends in a
traceback; and a process started with a shell's ``&`` inherits SIGINT as ignored, which an
explicit handler overrides. Here a signal only sets a flag; the spin loop waits at most
``SPIN_PERIOD`` so an idle node notices it too, then ``on_stop`` runs (stop a plan, close a bag)
before the node is destroyed.

An exception escaping a callback (nodes derive from :class:`.callback_guard.GuardedNode`, so
only one the guard could not see) is logged, throttled per exception type, and spinning goes on:
no input stops a node.
"""

from __future__ import annotations

from collections.abc import Callable
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from threadpoolctl import threadpool_limits

from modquad_common.errors import ModquadError

from .callback_guard import short_reason
from .executors import make_executor
from .throttle import KeyedThrottle

SPIN_PERIOD = 0.1  # s, the longest a stop signal waits to be noticed
#: Exit status when the node cannot start (an invalid parameter, file or setting).
EXIT_BAD_CONFIGURATION = 2


def spin_node(
    make_node: Callable[[], Node],
    name: str,
    args: list[str] | None = None,
    *,
    threads: int = 1,
    startup_errors: tuple[type[BaseException], ...] = (),
    on_stop: Callable[[Node], int | None] | None = None,
) -> int:
    """Create the node, spin it until a stop signal or shutdown, clean up; return the exit status.

    Parameters
    ----------
    make_node : callable
        Builds the node (after ``rclpy.init``). A ModquadError, ParameterException or one of
        ``startup_errors`` raised here is printed as ``<name>: error: ...`` and gives exit
        status 2.
    threads : int
        1: a single-threaded executor (rclpy's EventsExecutor, or the one MODQUAD_EXECUTOR
        names: :mod:`.executors`); more: a multi-threaded one with that many threads.
    on_stop : callable or None
        Called with the node after the spin ends, before it is destroyed; may return a non-zero
        exit status (e.g. a bag that could not be closed).
    """
    # One BLAS thread per node process: the cores' matrix products are small and skinny (a
    # threaded OpenBLAS is slower on them and competes with the other nodes for the cores), and a
    # fixed summation order keeps lockstep runs bit-identical.
    threadpool_limits(limits=1, user_api="blas")
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    previous = {
        s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)
    }
    executor = None
    node = None
    code = 0
    try:
        try:
            executor = make_executor(threads)
            node = make_node()
        except (ModquadError, ParameterException, *startup_errors) as error:
            print(f"{name}: error: {error}", file=sys.stderr, flush=True)
            return EXIT_BAD_CONFIGURATION
        executor.add_node(node)
        unhandled = KeyedThrottle(node.get_logger().error)
        while not stop.is_set() and rclpy.ok():
            try:
                executor.spin_once(timeout_sec=SPIN_PERIOD)
            except ExternalShutdownException:
                raise
            except Exception as error:  # noqa: BLE001 -- last line of defence behind GuardedNode
                text = f"a callback raised {short_reason(error)}; the node keeps spinning"
                unhandled(type(error).__name__, text)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_stop is not None:
                code = on_stop(node) or 0
            executor.shutdown(timeout_sec=5.0)
            node.destroy_node()
        elif executor is not None:
            executor.shutdown(timeout_sec=5.0)
        rclpy.try_shutdown()
        for s, handler in previous.items():
            signal.signal(s, handler)
    return code
