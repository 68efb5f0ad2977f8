"""Recorder designs measured against the shipped one by ``bench_recorder.py --compare``.

Run as ``python benchmarks/recorder_candidates.py DESIGN --ros-args ...`` (the recorder's own
parameters). Each design is the shipped :class:`RecorderNode` with one thing changed:

* ``writer_thread``: the subscription callbacks only queue (receive time, bytes); a writer
  thread owns the bag (writes, syncs, closes), so MCAP writing never runs in a callback;
* ``take_all``: each callback, after its message, takes every further message its
  subscription holds (a take-all loop per wake-up of the wait set): with the single-threaded
  executor (MODQUAD_EXECUTOR=single_threaded) the wait set is rebuilt once per batch instead
  of once per message.

The executor, the subscription depth and the middleware's reader cap are set from outside
(MODQUAD_EXECUTOR, ``-p queue_depth:=N``, the environment): see ``bench_recorder.py``.
"""

from __future__ import annotations

import queue
import sys
import threading

from modquad_sim.recorder import RecorderNode, run_recorder

_SYNC = object()  # queue markers for the writer thread
_STOP = object()


class WriterThreadRecorder(RecorderNode):
    """Callbacks queue what they receive; one writer thread writes, syncs and closes the bag."""

    def __init__(self) -> None:
        self._pending: queue.SimpleQueue = queue.SimpleQueue()
        super().__init__()
        self._writer_thread = threading.Thread(target=self._write_loop, daemon=True)
        self._writer_thread.start()

    def _on_message(self, topic: str, data: bytes) -> None:
        self._pending.put((topic, self.get_clock().now().nanoseconds, data))

    def _sync(self) -> None:
        self._pending.put(_SYNC)

    def _write_loop(self) -> None:
        while (item := self._pending.get()) is not _STOP:
            if item is _SYNC:
                RecorderNode._sync(self)
            else:
                self._record(*item)

    def close(self) -> None:
        self.sync_timer.cancel()
        self.drain()  # into the queue
        self._pending.put(_STOP)
        self._writer_thread.join()
        self.writer.close()
        self.get_logger().info(
            f"bag closed: {self.settings.output} ({sum(self.counts.values())} messages)"
        )


class TakeAllRecorder(RecorderNode):
    """Each callback takes every message its subscription holds, not just the one it got."""

    def _subscribe(self, topic: str, typename: str):
        subscription = super()._subscribe(topic, typename)
        one = subscription.callback

        def take_all(data: bytes) -> None:
            one(data)
            with subscription.handle:
                take = subscription.handle.take_message
                while (taken := take(subscription.msg_type, True)) is not None:
                    one(taken[0])

        subscription.callback = take_all
        return subscription


DESIGNS = {"writer_thread": WriterThreadRecorder, "take_all": TakeAllRecorder}


def main() -> int:
    if len(sys.argv) < 2 or sys.argv[1] not in DESIGNS:
        print(f"usage: recorder_candidates.py {{{','.join(DESIGNS)}}} --ros-args ...")
        return 2
    return run_recorder(DESIGNS[sys.argv[1]], [sys.argv[0], *sys.argv[2:]])


if __name__ == "__main__":
    raise SystemExit(main())
