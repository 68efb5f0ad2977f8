"""No callback raises out of the executor: a guard around every callback of a node.

:class:`GuardedNode` is an rclpy ``Node`` whose ``create_subscription`` / ``create_service`` /
``create_timer`` wrap the callback in :func:`guard_callback` (rclpy's own parameter services go
through ``create_service`` too). An exception a callback did not handle -- a bug, or input no
validation foresaw -- is logged with its type and its first line (throttled per callback:
:class:`KeyedThrottle`) and the node keeps serving: a service answers ``success=false`` with the
reason when its response has those fields (std_srvs/Trigger, modquad's services), else the
default response. Domain errors (ModquadError) keep being handled, with their own message, in
the callbacks themselves; the guard is the last line of defence, not the validation.
"""

from __future__ import annotations

from collections.abc import Callable
import functools
import inspect

from rclpy.node import Node

from .throttle import KeyedThrottle

#: Characters of an error text put into a log line or a service answer.
MAX_REASON_CHARS = 300


def short_reason(error: BaseException) -> str:
    """``Type: first line`` of an exception, at most :data:`MAX_REASON_CHARS` characters."""
    lines = str(error).strip().splitlines()
    text = f"{type(error).__name__}: {lines[0]}" if lines else type(error).__name__
    return text if len(text) <= MAX_REASON_CHARS else text[: MAX_REASON_CHARS - 3] + "..."


def guard_callback(
    callback: Callable, label: str, throttle: KeyedThrottle, service: bool = False
) -> Callable:
    """``callback`` that logs (through ``throttle``, keyed by ``label``) any exception it raises
    instead of letting it reach the executor. A ``service`` callback, called with (request,
    response), then returns the response with ``success=False`` and the reason when it has those
    fields (rclpy inspects the callback's signature: ``functools.wraps`` keeps it visible).
    """

    def refused(error: Exception, args: tuple):
        reason = short_reason(error)
        throttle(label, f"{label}: unhandled {reason}; the node keeps running")
        if not service:
            return None
        response = args[1]
        if hasattr(response, "success"):
            response.success = False
        if hasattr(response, "message"):
            response.message = f"internal error: {reason}"
        return response

    if inspect.iscoroutinefunction(callback):

        @functools.wraps(callback)
        async def guarded_async(*args):
            try:
                return await callback(*args)
            except Exception as error:  # noqa: BLE001 -- the executor must never see it
                return refused(error, args)

        return guarded_async

    @functools.wraps(callback)
    def guarded(*args):
        try:
            return callback(*args)
        except Exception as error:  # noqa: BLE001 -- the executor must never see it
            return refused(error, args)

    return guarded


class GuardedNode(Node):
    """A Node every subscription, service and timer callback of which is wrapped by
    :func:`guard_callback` (one :class:`KeyedThrottle` per node, keyed by callback).
    """

    @property
    def callback_throttle(self) -> KeyedThrottle:
        """The node's throttle of unhandled-error lines (created at first use: rclpy's Node
        creates its parameter services during ``__init__``).
        """
        throttle = self.__dict__.get("_callback_throttle")
        if throttle is None:
            throttle = self.__dict__["_callback_throttle"] = KeyedThrottle(self.get_logger().error)
        return throttle

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kwargs):
        guarded = guard_callback(callback, f"subscription {topic}", self.callback_throttle)
        return super().create_subscription(msg_type, topic, guarded, qos_profile, **kwargs)

    def create_service(self, srv_type, srv_name, callback, **kwargs):
        guarded = guard_callback(
            callback, f"service {srv_name}", self.callback_throttle, service=True
        )
        return super().create_service(srv_type, srv_name, guarded, **kwargs)

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        label = f"timer {getattr(callback, '__name__', 'callback')}"
        guarded = guard_callback(callback, label, self.callback_throttle)
        return super().create_timer(timer_period_sec, guarded, *args, **kwargs)


__all__ = ["GuardedNode", "guard_callback", "short_reason"]
