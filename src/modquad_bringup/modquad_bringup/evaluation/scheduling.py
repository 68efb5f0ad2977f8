"""Where the study's independent tasks (flights, Fig. 7 inventories) run: local processes (the
default) or a Dask distributed cluster (the optional extra ``ros2_ws/requirements-cluster.txt``).

Every task is a pure function of its arguments (seeded), so the results do not depend on where
or in which order the tasks run: :func:`parallel_map` returns them in task order, and a run on
a cluster is bit-identical to a local one (``test_evaluation_scheduling.py``).

Scheduler strings (``reproduce --scheduler``):

* ``local:N`` -- a Dask ``LocalCluster`` of N single-threaded worker processes on 127.0.0.1;
* ``tcp://HOST:PORT`` (any address ``distributed.Client`` takes) -- a running scheduler whose
  workers have the same modquad workspace installed (``bash ros2_ws/bootstrap.sh``, then
  ``pip install --no-deps -r ros2_ws/requirements-cluster.txt``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
import contextlib
from dataclasses import dataclass
from typing import Any, TypeVar

from modquad_common.errors import ModquadError

Task = TypeVar("Task")
Outcome = TypeVar("Outcome")


class SchedulerError(ModquadError):
    """A scheduler string that names no scheduler, or Dask is not installed."""


@dataclass(frozen=True)
class DaskScheduler:
    """Tasks sent to a connected ``distributed.Client`` (see :func:`dask_scheduler`)."""

    client: Any
    description: str

    @property
    def workers(self) -> int:
        """Worker processes the scheduler knows now."""
        return len(self.client.scheduler_info()["workers"])

    def map(self, function: Callable[[Task], Outcome], tasks: Sequence[Task]) -> list[Outcome]:
        """``[function(t) for t in tasks]`` on the cluster, in task order."""
        futures = self.client.map(function, list(tasks), pure=False)
        return list(self.client.gather(futures))


#: Processes (an int >= 1) or a Dask cluster.
Workers = int | DaskScheduler


def parse_scheduler(text: str) -> tuple[str, int | str]:
    """("local", N) for "local:N", ("address", text) for anything else; refuses "local:x"."""
    if text.startswith("local:"):
        count = text.split(":", 1)[1]
        if not count.isdigit() or int(count) < 1:
            raise SchedulerError(f"local:N needs N >= 1 worker processes, got {text!r}")
        return "local", int(count)
    if "://" not in text:
        raise SchedulerError(
            f"a scheduler is local:N or an address like tcp://host:8786, got {text!r}"
        )
    return "address", text


@contextlib.contextmanager
def dask_scheduler(text: str) -> Iterator[DaskScheduler]:
    """A connected :class:`DaskScheduler` for ``text`` (module docstring), closed on exit (a
    local cluster is shut down with it).
    """
    kind, value = parse_scheduler(text)
    try:
        from distributed import Client, LocalCluster
    except ImportError as error:  # the optional extra is not installed
        raise SchedulerError(
            "--scheduler needs Dask distributed: pip install --no-deps -r "
            "ros2_ws/requirements-cluster.txt (in the workspace venv)"
        ) from error
    if kind == "local":
        with (
            LocalCluster(
                n_workers=int(value),
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            ) as cluster,
            Client(cluster) as client,
        ):
            yield DaskScheduler(client, f"Dask LocalCluster, {value} worker processes")
        return
    with Client(str(value)) as client:
        scheduler = DaskScheduler(client, f"Dask scheduler {value}")
        yield scheduler


def parallel_map(
    function: Callable[[Task], Outcome],
    tasks: Sequence[Task],
    workers: Workers,
    chunksize: int = 1,
) -> list[Outcome]:
    """``[function(t) for t in tasks]`` in task order: on a Dask cluster, in ``workers`` local
    processes when it is an int > 1 (``chunksize`` tasks sent at a time), else here.
    """
    if isinstance(workers, DaskScheduler):
        return workers.map(function, tasks)
    if workers <= 1 or len(tasks) <= 1:
        return [function(task) for task in tasks]
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(function, tasks, chunksize=chunksize))


def chunk_for(tasks: int, workers: Workers) -> int:
    """Tasks per chunk of a local pool: about four chunks per process."""
    processes = 1 if isinstance(workers, DaskScheduler) else max(1, workers)
    return max(1, tasks // (4 * processes))
