"""Random collection (Step 1) split over worker processes, merged into one deterministic log, and the
log writer behind `reflexc collect`."""

from __future__ import annotations

import json
import multiprocessing
import os
import queue
import random
import signal
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from reflexc.errors import ReflexcError
from reflexc.files import AtomicWriter
from reflexc.logs.jsonl import RawTransition, header, transition_line
from reflexc.robots.collect import CollectStats, collect
from reflexc.spec.model import Spec

# Workers report progress this often (transitions); more often costs pickling, less makes a jumpy bar.
PROGRESS_EVERY = 100

Progress = Callable[[int, int], None]  # (transitions collected so far, transitions asked for)


@dataclass(frozen=True)
class Share:
    """What one worker collects: `transitions` of them with collection seed `seed`."""

    worker: int
    transitions: int
    seed: int


def worker_seed(seed: int, worker: int, jobs: int) -> int:
    """The collection seed of `worker` out of `jobs`; with one job it is `seed` itself.

    Derived from all three, so 2 jobs and 3 jobs give different (but each reproducible) logs,
    and no worker repeats another's problems or action sequence.
    """
    if jobs == 1:
        return seed
    return random.Random(f"reflexc:parallel:{seed}:{worker}:{jobs}").getrandbits(63)


def plan_shares(transitions: int, seed: int, jobs: int) -> list[Share]:
    """Split `transitions` over `jobs` workers: the first `transitions % jobs` take one more."""
    if jobs < 1:
        raise ReflexcError(f"--jobs must be at least 1, not {jobs}")
    if transitions < 0:
        raise ReflexcError(f"cannot collect a negative number of transitions ({transitions})")
    base, extra = divmod(transitions, jobs)
    return [Share(w, base + (1 if w < extra else 0), worker_seed(seed, w, jobs)) for w in range(jobs)]


def merge(parts: Sequence[Sequence[RawTransition]]) -> list[RawTransition]:
    """Worker 0's transitions, then worker 1's, ...; episodes renumbered to follow on, so they stay unique."""
    out: list[RawTransition] = []
    offset = 0
    for part in parts:
        if offset == 0:
            out.extend(part)
        else:
            out.extend(replace(t, episode=t.episode + offset) for t in part)
        if part:
            offset += max(t.episode for t in part) + 1
    return out


def _work(
    spec: Spec, share: Share, results: Any, robot: str | None = None, parent: int | None = None
) -> None:
    """A worker process: collect its share and send progress, then the transitions (or the error)."""
    # Ctrl-C goes to the whole process group; the parent alone handles it (and ends the workers),
    # so that an interrupt prints one message and no worker tracebacks. SIGTERM ends a worker.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        reported = 0

        def on_step(stats: CollectStats) -> None:
            nonlocal reported
            if stats.transitions - reported >= PROGRESS_EVERY:
                if parent is not None and os.getppid() != parent:
                    # The parent was killed outright (SIGKILL) and could not end us: stop too.
                    os._exit(1)
                results.put(("progress", share.worker, stats.transitions - reported))
                reported = stats.transitions

        part = list(collect(spec, share.transitions, share.seed, on_step, robot=robot))
        results.put(("progress", share.worker, len(part) - reported))
        results.put(("done", share.worker, part))
    except BaseException as exc:  # noqa: BLE001 - everything must reach the parent, which re-raises
        results.put(("error", share.worker, f"{type(exc).__name__}: {exc}"))


def collect_parallel(
    spec: Spec,
    transitions: int,
    seed: int,
    jobs: int,
    on_progress: Progress | None = None,
    robot: str | None = None,
) -> list[RawTransition]:
    """`collect` split over `jobs` processes; the same (spec, transitions, seed, jobs) give the same list.

    With jobs=1 this is `collect(spec, transitions, seed)` itself, run in this process. With
    more, worker w runs `collect` on its share (`plan_shares`) with `worker_seed(seed, w, jobs)`
    in a spawned process, and the parts are merged in worker order (`merge`). A worker's error
    is raised here as a ReflexcError; on any exception (Ctrl-C too) the workers are ended.
    """
    shares = plan_shares(transitions, seed, jobs)
    if jobs == 1:
        done = 0

        def on_step(stats: CollectStats) -> None:
            nonlocal done
            done = stats.transitions
            if on_progress is not None and (done % PROGRESS_EVERY == 0 or done == transitions):
                on_progress(done, transitions)

        return list(collect(spec, transitions, seed, on_step, robot=robot))
    # spawn, not fork: a forked child inherits the parent's threads' locks (e.g. a progress bar's)
    # in whatever state they were; spawn costs an interpreter start per worker, well under a second.
    ctx = multiprocessing.get_context("spawn")
    results = ctx.Queue()
    procs = [
        ctx.Process(target=_work, args=(spec, s, results, robot, os.getpid()), daemon=True) for s in shares
    ]
    parts: dict[int, list[RawTransition]] = {}
    collected = 0
    finished = False
    try:
        for p in procs:
            p.start()
        while len(parts) < len(procs):
            try:
                kind, worker, payload = results.get(timeout=1.0)
            except queue.Empty:
                dead = [i for i, p in enumerate(procs) if i not in parts and p.exitcode not in (None, 0)]
                if dead:
                    raise ReflexcError(
                        f"collection worker {dead[0]} died (exit code {procs[dead[0]].exitcode})"
                    ) from None
                continue
            if kind == "progress":
                collected += payload
                if on_progress is not None:
                    on_progress(collected, transitions)
            elif kind == "done":
                parts[worker] = payload
            else:
                raise ReflexcError(f"collection worker {worker} failed: {payload}")
        finished = True
    finally:
        # On any exception (Ctrl-C and SIGTERM too, which reflexc.cli.main raises as exceptions)
        # the workers are ended here, so none outlives the command.
        for p in procs:
            if not finished and p.is_alive():
                p.terminate()
        for p in procs:
            if p.pid is not None:  # started
                p.join(5.0)
                if p.is_alive():  # stuck, e.g. writing its part into a full pipe
                    p.kill()
                    p.join()
        results.close()
        results.cancel_join_thread()
    return merge([parts[w] for w in range(jobs)])


def _collect_share(spec: Spec, share: Share, robot: str | None) -> list[RawTransition]:
    return list(collect(spec, share.transitions, share.seed, robot=robot))


def collect_on(
    executor: Any, spec: Spec, transitions: int, seed: int, jobs: int, robot: str | None = None
) -> list[RawTransition]:
    """collect_parallel's shares run on `executor` (reflexc.robots.executors, e.g. Ray) and merged
    the same way: the same list as collect_parallel(spec, transitions, seed, jobs)."""
    shares = plan_shares(transitions, seed, jobs)
    return merge(list(executor.map(_collect_share, [(spec, share, robot) for share in shares])))


def count(stats: CollectStats, goal_sensors: tuple[str, ...], t: RawTransition) -> None:
    """Add one transition to `stats` the way `collect` counts (problems by new episode numbers)."""
    if stats.transitions == 0 or t.step == 0:
        stats.problems += 1
    stats.transitions += 1
    stats.solved += t.solved
    for name in goal_sensors:
        if t.after[name] != t.before[name]:
            per = stats.goal_values.setdefault(name, {})
            key = str(int(t.after[name]))
            per[key] = per.get(key, 0) + 1


def write_log(
    spec: Spec,
    path: str | os.PathLike[str],
    transitions: int,
    seed: int,
    jobs: int = 1,
    progress: Progress | None = None,
    robot: str | None = None,
    executor: Any = None,
) -> CollectStats:
    """Collect with `jobs` processes and write header + transitions to `path` whole or not at all.

    jobs=1 streams `collect` straight into the file (the same bytes `reflexc collect` writes);
    more jobs collect in memory with `collect_parallel`, then write. Any exception, Ctrl-C
    included, leaves no file (and no temp file) behind and propagates to the caller.
    `progress(done, total)` is called every PROGRESS_EVERY transitions and at the end.
    With an `executor` (Ray, say), the `jobs` shares run there instead (collect_on): the same bytes.
    """
    goal_sensors = tuple(s.name for s in spec.sensors if s.goal)
    stats = CollectStats()
    with AtomicWriter(path) as handle:
        handle.write(json.dumps(header(spec)) + "\n")
        if executor is not None:
            source = iter(collect_on(executor, spec, transitions, seed, jobs, robot))
        elif jobs == 1:
            # Streaming keeps memory flat for long single-process runs.
            source = collect(spec, transitions, seed, robot=robot)
        else:
            source = iter(collect_parallel(spec, transitions, seed, jobs, progress, robot))
        for t in source:
            handle.write(transition_line(t) + "\n")
            count(stats, goal_sensors, t)
            if (
                jobs == 1
                and executor is None
                and progress is not None
                and stats.transitions % PROGRESS_EVERY == 0
            ):
                progress(stats.transitions, transitions)
    if (jobs == 1 or executor is not None) and progress is not None and stats.transitions % PROGRESS_EVERY:
        progress(stats.transitions, transitions)
    return stats
