"""Where a sweep's runs execute: a local process pool, or Ray tasks on a cluster.

Both run the same function on the same items and report each item's outcome as it finishes: its value, the
exception it raised, or that its worker process died (a crash: recorded, and the sweep goes on). Both also
give an ordered ``map`` for callers that want every result in order (a gain table's rows, an optimiser's
population).

The local pool is sized from ``os.sched_getaffinity`` (the CPUs this process may use: a container's or a
cluster job's allocation), not ``os.cpu_count`` (the machine's). At most one run per worker is in flight, so
when a worker dies the runs it may have held are known; each is run again alone, and the one that kills its
worker again is the crash.
"""

from __future__ import annotations

import os
import signal
import socket
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any, Protocol

from dezniro.errors import InputError


class BackendError(InputError):
    """A backend that cannot start: Ray missing, a cluster that cannot be reached, a bad worker count."""


@dataclass(frozen=True)
class Outcome:
    """How one item ended: ``value`` when it returned, else ``error`` (its exception's text), and ``crashed``
    when its worker process died under it."""

    value: Any = None
    error: str | None = None
    crashed: bool = False


def available_cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class Backend(Protocol):
    """Runs a function over items, in parallel."""

    name: str
    workers: int
    shares_disk: bool  # whether every worker reads and writes the driver's disk

    def outcomes(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Outcome]]:
        """(index, outcome) of every item, in the order they finish."""
        ...

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """Every item's value, in order; the first exception is raised."""
        ...

    def close(self) -> None:
        """Free the workers."""


_interruptible = False  # in a local worker: whether Ctrl-C interrupts the item it runs (as it would the parent)


def _init_worker(interruptible: bool) -> None:
    """An idle worker leaves Ctrl-C to the parent; while it runs an item, Ctrl-C (a terminal sends it to the
    whole process group) interrupts the item, unless the parent itself was started with Ctrl-C ignored."""
    global _interruptible
    _interruptible = interruptible
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _call(fn: Callable[[Any], Any], item: Any) -> Outcome:
    previous = signal.signal(signal.SIGINT, signal.default_int_handler) if _interruptible else None
    try:
        return Outcome(value=fn(item))
    except Exception as err:  # noqa: BLE001 - recorded against the item; the sweep goes on
        return Outcome(error=f"{type(err).__name__}: {err}")
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


class LocalBackend:
    """A process pool on this machine."""

    name = "local"
    shares_disk = True  # its workers read the driver's files and write its folders

    def __init__(self, jobs: int = 0) -> None:
        if jobs < 0:
            raise BackendError(f"--jobs {jobs}: expected 1 or more (0: one per CPU this process may use)")
        self.workers = jobs or available_cpus()
        self._pool: ProcessPoolExecutor | None = None

    def _fresh_pool(self, workers: int | None = None) -> ProcessPoolExecutor:
        interruptible = signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
        return ProcessPoolExecutor(max_workers=workers or self.workers, initializer=_init_worker,
                                   initargs=(interruptible,))

    def outcomes(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Outcome]]:
        todo = list(range(len(items)))
        suspects: list[int] = []
        pool = self._fresh_pool()
        try:
            while todo or suspects:
                if suspects:  # after a worker died: each run it may have held, alone in a fresh pool
                    pool.shutdown(wait=True, cancel_futures=True)
                    for i in suspects:
                        solo = self._fresh_pool(1)
                        try:
                            yield i, solo.submit(_call, fn, items[i]).result()
                        except BrokenProcessPool:
                            yield i, Outcome(error="its worker process died (a crash in native code or the "
                                                   "machine's memory ran out)", crashed=True)
                        finally:
                            solo.shutdown(wait=True, cancel_futures=True)
                    suspects = []
                    pool = self._fresh_pool()
                running: dict[Future[Outcome], int] = {}
                while todo or running:
                    while todo and len(running) < self.workers:
                        i = todo.pop(0)
                        running[pool.submit(_call, fn, items[i])] = i
                    done, _ = wait(running, return_when=FIRST_COMPLETED)
                    broken = False
                    for future in done:
                        i = running.pop(future)
                        try:
                            yield i, future.result()
                        except BrokenProcessPool:
                            suspects.append(i)
                            broken = True
                    if broken:
                        suspects += list(running.values())
                        break
        finally:
            pool.shutdown(wait=True, cancel_futures=True)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        if self.workers == 1 or len(items) <= 1:
            return [fn(item) for item in items]
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers)
        return list(self._pool.map(fn, items))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __call__(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        """``backend(fn, items)``: the ordered map, in the form scipy's ``workers=`` takes."""
        return self.map(fn, items)


RAY_HINT = "pip install 'dezniro[ray]' (or: make venv installs it from requirements-ray.lock)"


class RayBackend:
    """Ray tasks on the cluster at ``address`` (``auto``: the one this machine belongs to), or on a local Ray
    started for the sweep and stopped after it."""

    name = "ray"
    shares_disk = False  # a cluster's nodes need not share one: runs carry their inputs and return their files

    def __init__(self, address: str | None = None, jobs: int = 0) -> None:
        if jobs < 0:
            raise BackendError(f"--jobs {jobs}: expected 1 or more (0: every CPU of the cluster)")
        try:
            import ray
        except ImportError:
            raise BackendError(f"--backend ray: Ray is not installed; {RAY_HINT}") from None
        self._ray = ray
        if address is not None:
            check_reachable(address)
        try:
            if address is None:
                # address="local": a Ray of the sweep's own, never a cluster that happens to run on this machine
                ray.init(address="local", num_cpus=jobs or available_cpus(), include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
            else:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as err:  # noqa: BLE001 - Ray raises ConnectionError, ValueError or its own errors
            raise BackendError(f"--address {address}: cannot reach a Ray cluster there: "
                               f"{str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.workers = min(jobs, cpus) if jobs else cpus
        self._task = ray.remote(num_cpus=1, max_retries=0)(_call)  # a crashed run is recorded, not retried

    def outcomes(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> Iterator[tuple[int, Outcome]]:
        ray = self._ray
        task = self._task
        todo = list(range(len(items)))
        running: dict[Any, int] = {}
        try:
            while todo or running:
                while todo and len(running) < self.workers:
                    i = todo.pop(0)
                    running[task.remote(fn, items[i])] = i
                done, _ = ray.wait(list(running), num_returns=1)
                for ref in done:
                    i = running.pop(ref)
                    try:
                        yield i, ray.get(ref)
                    except (ray.exceptions.WorkerCrashedError, ray.exceptions.NodeDiedError,
                            ray.exceptions.OutOfMemoryError) as err:
                        yield i, Outcome(error=f"its Ray worker died: {type(err).__name__}", crashed=True)
                    except ray.exceptions.RayError as err:
                        yield i, Outcome(error=f"{type(err).__name__}: {str(err).splitlines()[0]}")
        finally:
            # Runs about to finish are let finish (a short grace) and only those still running are cancelled:
            # Ray's driver aborts on its own check ("Tried to complete task that was not pending") when a cancel
            # crosses a task's completion, which a sweep of 0.1 s runs can hit on Ctrl-C (seen once in five test runs).
            if running:
                finished, _ = ray.wait(list(running), num_returns=len(running), timeout=CANCEL_GRACE_S)
                for ref in set(running) - set(finished):
                    ray.cancel(ref)

    def map(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        results: list[Any] = [None] * len(items)
        for i, outcome in self.outcomes(fn, items):
            if outcome.error is not None:
                raise RuntimeError(f"item {i}: {outcome.error}")
            results[i] = outcome.value
        return results

    def __call__(self, fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
        return self.map(fn, items)

    def close(self) -> None:
        self._ray.shutdown()


CANCEL_GRACE_S = 1.0  # how long a Ctrl-C'd sweep lets its remote runs in flight finish before cancelling them


def check_reachable(address: str, timeout_s: float = 3.0) -> None:
    """Refuse at once a ``host:port`` (or ``ray://host:port``) where nothing listens: Ray itself would retry
    for minutes. ``auto`` is left to Ray."""
    if address == "auto":
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not port.isdigit():
        raise BackendError(f"--address {address!r}: expected HOST:PORT (the Ray head's GCS port, e.g. 6379), "
                           "ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except OSError as err:
        raise BackendError(f"--address {address}: no Ray cluster reachable there ({err.strerror or err})") from None


def make_backend(name: str, jobs: int = 0, address: str | None = None) -> Backend:
    """``local`` or ``ray``; a BackendError (one line) for anything that cannot start."""
    if name == "local":
        if address is not None:
            raise BackendError("--address is for --backend ray")
        return LocalBackend(jobs)
    if name == "ray":
        return RayBackend(address, jobs)
    raise BackendError(f"--backend {name!r}: expected local or ray")
