"""Where independent jobs run: in this process, on a local process pool (the default), or on Ray.

Collection shares, evaluation problems and benchmark sweeps are pure functions of their
arguments, so they may run anywhere; an executor runs `fn` on each argument tuple and gives
the results in the order of the tuples, so the output is the same bytes wherever it ran.
`EXECUTORS` names them for `--executor`; Ray is an optional extra (`pip install reflexc[ray]`),
imported only when asked for.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import socket
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from typing import Any

from reflexc.errors import ReflexcError


def cpu_count() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def _ignore_sigint() -> None:
    # Ctrl-C reaches the whole process group; only the parent handles it (and ends the pool).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class Serial:
    """Every job in this process, one after another."""

    name = "serial"
    workers = 1

    def map(self, fn: Callable[..., Any], jobs: Iterable[Sequence[Any]]) -> Iterator[Any]:
        for args in jobs:
            yield fn(*args)

    def close(self) -> None:
        pass


class LocalPool:
    """A pool of `workers` spawned processes on this machine (spawn, not fork: a forked child
    would inherit the parent's locks, a progress bar's among them, in whatever state they were)."""

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = workers or cpu_count()
        if self.workers < 1:
            raise ReflexcError(f"--jobs must be at least 1, not {self.workers}")
        self._pool: ProcessPoolExecutor | None = None

    def map(self, fn: Callable[..., Any], jobs: Iterable[Sequence[Any]]) -> Iterator[Any]:
        if self._pool is None:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=_ignore_sigint)
        try:
            futures = [self._pool.submit(fn, *args) for args in jobs]
            for future in futures:
                yield future.result()
        except BrokenProcessPool:
            raise ReflexcError(
                "a worker process of the local pool died; run with --jobs 1 to see why"
            ) from None
        finally:
            for future in futures:
                future.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


# How long the address of a Ray cluster has to answer: ray.init waits much longer on an address
# where nothing listens, so a mistyped --address would look like a hang.
REACH_SECONDS = 5.0


def check_ray_address(address: str | None, timeout: float = REACH_SECONDS) -> None:
    """Refuse a Ray address that names a host and port where nothing answers, in one line that
    says what to give instead. None, "auto" and "local" name no host and are Ray's to resolve."""
    if address is None or address in ("auto", "local"):
        return
    target = address.split("://", 1)[1] if "://" in address else address
    host, colon, port = target.rstrip("/").rpartition(":")
    host = host.strip("[]")  # an IPv6 host is written [::1]:6379
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ReflexcError(
            f"--address {address!r} is not a Ray address: give the head's host:port (port 6379 unless "
            "it was started with another), ray://host:port for Ray Client (port 10001), or auto"
        )
    try:
        with socket.create_connection((host, int(port)), timeout=timeout):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ReflexcError(
            f"--address {address}: nothing answers at {host}:{port} within {timeout:g} s ({reason}); "
            "start the cluster's head there (ray start --head) or give the address it prints"
        ) from None


class RayPool:
    """Jobs as Ray tasks: on a cluster at `address` ("auto": the one this machine belongs to), or
    on a Ray started here when `address` is None. Results come back in the order of the jobs."""

    name = "ray"

    def __init__(self, workers: int | None = None, address: str | None = None):
        try:
            import ray
        except ImportError:
            raise ReflexcError(
                "--executor ray needs Ray: pip install 'reflexc[ray]' (or pip install ray)"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            check_ray_address(address)
            try:
                ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
            except Exception as exc:  # noqa: BLE001 - Ray raises many kinds; each is one line here
                where = f"the Ray cluster at {address}" if address else "a local Ray"
                raise ReflexcError(f"--executor ray: cannot start or join {where} ({exc})") from None
        self.workers = workers or int(ray.cluster_resources().get("CPU", 1))

    def map(self, fn: Callable[..., Any], jobs: Iterable[Sequence[Any]]) -> Iterator[Any]:
        remote = self._ray.remote(fn)
        refs = [remote.remote(*args) for args in jobs]
        for ref in refs:
            yield self._ray.get(ref)

    def close(self) -> None:
        pass  # Ray stays up for the next map; it ends with this process


EXECUTORS = ("local", "ray", "serial")


def make_executor(name: str = "local", jobs: int | None = None, address: str | None = None) -> Any:
    """The executor `name` (EXECUTORS) with `jobs` workers (None: every core here, or the cluster's);
    jobs=1 with the local executor runs in this process."""
    if name == "serial" or (name == "local" and jobs == 1):
        if address is not None:
            raise ReflexcError("--address applies to --executor ray")
        return Serial()
    if name == "local":
        if address is not None:
            raise ReflexcError("--address applies to --executor ray")
        return LocalPool(jobs)
    if name == "ray":
        return RayPool(jobs, address)
    raise ReflexcError(f"unknown executor {name!r}; one of {', '.join(EXECUTORS)}")


@contextmanager
def pool_closed(executor: Any) -> Iterator[Any]:
    """`executor`, closed when the block ends however it ends."""
    try:
        yield executor
    finally:
        executor.close()
