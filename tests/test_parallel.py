"""Parallel collection (reflexc.robots.parallel) and the atomic log writer behind `collect --jobs`."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from reflexc.errors import ReflexcError
from reflexc.logs.jsonl import RawTransition, header, read_log, transition_line
from reflexc.robots import parallel as commands
from reflexc.robots.collect import collect
from reflexc.robots.parallel import collect_parallel, merge, plan_shares, worker_seed, write_log
from reflexc.spec.model import SimulatorBinding
from tests.sim_helpers import rover_spec_for_tests

SPEC = rover_spec_for_tests()
# Small budgets make several episodes per worker, so renumbering is exercised.
SMALL = dataclasses.replace(SPEC, simulator=SimulatorBinding("rover", {"step_budget": 40}))


def test_shares_split_the_work_floor_and_ceil() -> None:
    shares = plan_shares(301, 7, 3)
    assert [s.transitions for s in shares] == [101, 100, 100]
    assert [s.seed for s in shares] == [worker_seed(7, w, 3) for w in range(3)]
    assert len({s.seed for s in shares}) == 3
    assert plan_shares(5, 7, 1)[0].seed == 7
    assert worker_seed(7, 0, 2) != worker_seed(7, 0, 3)
    with pytest.raises(ReflexcError, match="at least 1"):
        plan_shares(5, 7, 0)


def test_merge_renumbers_episodes_in_worker_order() -> None:
    def t(episode: int, step: int) -> RawTransition:
        return RawTransition(episode, step, {}, "TL", {})

    merged = merge([[t(0, 0), t(0, 1), t(1, 0)], [], [t(0, 0), t(2, 0)]])
    assert [(m.episode, m.step) for m in merged] == [(0, 0), (0, 1), (1, 0), (2, 0), (4, 0)]


def test_one_job_is_plain_collect() -> None:
    progress: list[tuple[int, int]] = []
    got = collect_parallel(SMALL, 250, 3, 1, lambda done, total: progress.append((done, total)))
    assert got == list(collect(SMALL, 250, 3))
    assert progress[-1] == (250, 250)


@pytest.fixture(scope="module")
def two_jobs() -> list[RawTransition]:
    return collect_parallel(SMALL, 301, 5, 2)


def test_two_jobs_are_built_from_plain_collect(two_jobs: list[RawTransition]) -> None:
    assert len(two_jobs) == 301
    first, second = plan_shares(301, 5, 2)
    part0 = list(collect(SMALL, first.transitions, first.seed))
    part1 = list(collect(SMALL, second.transitions, second.seed))
    assert two_jobs == merge([part0, part1])
    assert two_jobs[: len(part0)] == part0


def test_two_jobs_keep_episodes_unique(two_jobs: list[RawTransition]) -> None:
    keys = [(t.episode, t.step) for t in two_jobs]
    assert len(set(keys)) == len(keys)
    episodes = sorted({t.episode for t in two_jobs})
    assert episodes == list(range(len(episodes)))  # no gaps, no reuse across workers
    for e in episodes:
        steps = [t.step for t in two_jobs if t.episode == e]
        assert steps == list(range(len(steps)))


def test_a_failing_worker_is_reported() -> None:
    bad = dataclasses.replace(SPEC, simulator=SimulatorBinding("rover", {"field": 0.5}))
    with pytest.raises(ReflexcError, match="worker [01] failed: SimulatorError"):
        collect_parallel(bad, 10, 1, 2)


def test_write_log_one_job_is_header_then_collect(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    stats = write_log(SMALL, path, 120, 2, jobs=1)
    lines = path.read_text().splitlines()
    assert json.loads(lines[0]) == header(SMALL)
    assert lines[1:] == [transition_line(t) for t in collect(SMALL, 120, 2)]
    assert stats.transitions == 120 and stats.problems == len({json.loads(x)["episode"] for x in lines[1:]})
    assert len(list(read_log(path, SMALL))) == 120


def test_write_log_two_jobs_repeats_collect_parallel(tmp_path: Path, two_jobs: list[RawTransition]) -> None:
    # A second run with the same (seed, jobs), through the writer: the same transitions again.
    path = tmp_path / "log.jsonl.gz"
    progress: list[tuple[int, int]] = []
    stats = write_log(
        SMALL, path, 301, 5, jobs=2, progress=lambda done, total: progress.append((done, total))
    )
    assert progress[-1] == (301, 301) and all(b >= a for (a, _), (b, _) in zip(progress, progress[1:]))
    assert list(read_log(path, SMALL)) == [dataclasses.replace(t, line=i + 2) for i, t in enumerate(two_jobs)]
    assert stats.problems == len({t.episode for t in two_jobs})


@pytest.mark.parametrize("jobs", [1, 2])
def test_write_log_interrupted_leaves_no_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, jobs: int
) -> None:
    real = list(collect(SMALL, 30, 1))

    def interrupted(*args: object, **kwargs: object):  # type: ignore[no-untyped-def]
        yield from real[:20]
        raise KeyboardInterrupt

    monkeypatch.setattr(commands, "collect", interrupted)
    monkeypatch.setattr(commands, "collect_parallel", lambda *a, **k: interrupted())
    with pytest.raises(KeyboardInterrupt):
        write_log(SMALL, tmp_path / "log.jsonl", 30, 1, jobs=jobs)
    assert list(tmp_path.iterdir()) == []
