"""The paper's learning curve (Fig. 14): success and effort of what was learned so far, every few training problems.

Training runs over a stream of random training problems; every `every` problems the
knowledge is compiled from all records so far, emitted as a controller.py, imported and run
on the evaluation problems, next to three references on the same problems: the uniformly
random controller, the scripted rover that reads the true state (`oracle_policy`) and tabular
Q-learning trained on as many transitions (docs/guides/evaluation.md).
"""

from __future__ import annotations

import csv
import io
import json
import multiprocessing
import random
import signal
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from reflexc.errors import ReflexcError
from reflexc.logs.jsonl import RawTransition
from reflexc.pipeline import compile_raw
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.plan.network import Knowledge
from reflexc.robots.collect import EVAL_STREAM, TRAIN_STREAM, problem_seed
from reflexc.robots.registry import CheckedRobot, open_robot
from reflexc.runs import MODES
from reflexc.runs.baselines import QLearning
from reflexc.runs.evaluate import (
    Episode,
    ModulePolicy,
    Policy,
    emitted_controller,
    random_policy,
    run_episode,
)
from reflexc.spec.model import Spec

CURVE_FORMAT = 1
# In mode "learn", the share of commands replaced by random ones while moving by the knowledge
# (the default of `reflexc learn`).
EXPLORE = 0.2
REFERENCES = ("learned", "random", "oracle", "qlearning")


@dataclass(frozen=True)
class Score:
    """One controller on a checkpoint's evaluation problems; means are per solved problem."""

    solved: int
    problems: int
    mean_commands: float
    mean_movements: float

    @property
    def success_rate(self) -> float:
        return self.solved / self.problems if self.problems else 0.0


@dataclass(frozen=True)
class Checkpoint:
    """The curve after `training_problems` training problems (`transitions` records)."""

    index: int  # 1, 2, ...: checkpoint k comes after k * every training problems
    training_problems: int
    transitions: int
    solved_in_training: int  # training problems solved so far
    complete: bool  # whether the compiled knowledge had a complete subgoal chain
    layers: int
    learned: Score
    random: Score
    oracle: Score
    qlearning: Score

    def score(self, name: str) -> Score:
        if name not in REFERENCES:
            raise KeyError(name)
        value = getattr(self, name)
        assert isinstance(value, Score)
        return value


@dataclass(frozen=True)
class CurveSettings:
    """What a curve file must agree on to be resumed (max_problems may grow)."""

    spec: str
    spec_sha256: str
    seed: int
    every: int
    problems: int
    mode: str


OnCheckpoint = Callable[[Checkpoint, list[Checkpoint]], None]  # (the new one, all finished so far)


def score(episodes: Sequence[Episode]) -> Score:
    solved = [e for e in episodes if e.solved]
    n = len(solved)
    return Score(
        n,
        len(episodes),
        sum(e.commands for e in solved) / n if n else 0.0,
        sum(e.movements for e in solved) / n if n else 0.0,
    )


def eval_seeds(seed: int, problems: int) -> list[int]:
    """The evaluation problems, the same at every checkpoint (as `reflexc evaluate SPEC --controller`)."""
    return [problem_seed(EVAL_STREAM, seed, i) for i in range(problems)]


def _run(
    spec: Spec,
    make: Callable[[CheckedRobot], Policy],
    seeds: Sequence[int],
    fault: str | None = None,
    robot: str | None = None,
) -> Score:
    sim = open_robot(spec, robot, fault)
    policy = make(sim)
    return score([run_episode(spec, sim, policy, s) for s in seeds])


def learned_score(
    spec: Spec, knowledge: Knowledge, seeds: Sequence[int], fault: str | None = None, robot: str | None = None
) -> Score:
    """Emit the knowledge, import the emitted file in isolation, and run that (on a robot with
    `fault`, one of its FAULTS, when one is given; `robot` overrides the spec's)."""
    with emitted_controller(knowledge.network) as module:
        return _run(spec, lambda sim: ModulePolicy(module), seeds, fault, robot)


def qlearning_score(spec: Spec, transitions: int, seed: int, seeds: Sequence[int]) -> Score:
    from reflexc.robots.gym_env import RobotEnv  # Gymnasium is optional for the rest of reflexc

    learner = QLearning().train(RobotEnv(spec), transitions, seed)
    return _run(spec, lambda sim: learner.policy(), seeds)


@dataclass(frozen=True)
class _Task:
    """Everything one checkpoint's evaluation needs; a pure function of it (so any process may run it)."""

    index: int
    training_problems: int
    solved_in_training: int
    raw: tuple[RawTransition, ...]
    seed: int
    problems: int


def _evaluate_checkpoint(spec: Spec, task: _Task, references: tuple[Score, Score]) -> Checkpoint:
    seeds = eval_seeds(task.seed, task.problems)
    knowledge = compile_raw(spec, task.raw)
    return Checkpoint(
        task.index,
        task.training_problems,
        len(task.raw),
        task.solved_in_training,
        knowledge.complete,
        len(knowledge.network.layers),
        learned_score(spec, knowledge, seeds),
        references[0],
        references[1],
        qlearning_score(spec, len(task.raw), task.seed, seeds),
    )


def reference_scores(spec: Spec, seed: int, problems: int) -> tuple[Score, Score]:
    """The random controller and the scripted rover do not depend on training: run once per curve."""
    seeds = eval_seeds(seed, problems)
    return (
        _run(spec, lambda sim: random_policy(spec, seed), seeds),
        _run(spec, _reference, seeds),
    )


def _reference(sim: CheckedRobot) -> Policy:
    policy = sim.reference()
    if policy is None:
        raise ReflexcError(f"robot {sim.name} has no scripted reference policy for the curve's reference row")
    return policy


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group; only the parent handles it (and ends the pool).
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def training_problems(
    spec: Spec, seed: int, mode: str, every: int, knowledge_at: Callable[[list[RawTransition]], Knowledge]
) -> Iterator[tuple[int, int, list[RawTransition]]]:
    """The training stream: after every `every` problems, (problems so far, solved so far, all records).

    Mode "random" moves at random exactly as `reflexc collect` does (same action generator, same
    problems, a problem ends when solved or after the step budget), so its records are the
    first ones of `collect(spec, N, seed)`. Mode "learn" does so until the knowledge compiled at
    a checkpoint has a complete chain, and from then on moves by that knowledge with a share
    EXPLORE of random commands (the loop of `reflexc learn`, re-learned at every checkpoint).
    """
    if mode not in MODES:
        raise ReflexcError(f"unknown curve mode {mode!r}; choose one of {', '.join(MODES)}")
    sim = open_robot(spec)
    budget = sim.step_budget
    actions = spec.action_names
    rng = random.Random(f"reflexc:actions:{seed}")
    explore_rng = random.Random(f"reflexc:explore:{seed}")
    raw: list[RawTransition] = []
    executor: CycleGuard | None = None
    solved = 0
    problem = 0
    while True:
        readings = sim.reset(sim.new_problem(problem_seed(TRAIN_STREAM, seed, problem)))
        if executor is not None:
            executor.reset()
        for step in range(budget):
            action = None
            if executor is not None and explore_rng.random() >= EXPLORE:
                action = executor(readings)
            if action is None:
                action = rng.choice(actions)
            result = sim.execute(action)
            raw.append(
                RawTransition(problem, step, result.before, action, result.after, result.ticks, result.solved)
            )
            readings = result.after
            if result.solved:
                solved += 1
                break
        problem += 1
        if problem % every == 0:
            yield problem, solved, list(raw)
            if mode == "learn":
                knowledge = knowledge_at(raw)
                executor = CycleGuard(Executor(knowledge.network)) if knowledge.complete else None


def curve_settings(spec: Spec, seed: int, every: int, problems: int, mode: str) -> CurveSettings:
    return CurveSettings(spec.name, spec.source_sha256, seed, every, problems, mode)


def learning_curve(
    spec: Spec,
    seed: int,
    every: int = 10,
    problems: int = 40,
    max_problems: int = 60,
    mode: str = "random",
    jobs: int = 1,
    on_checkpoint: OnCheckpoint | None = None,
    resume: str | Path | None = None,
) -> list[Checkpoint]:
    """Checkpoints after every `every` of `max_problems` training problems, each evaluated on `problems`.

    Deterministic for (spec, seed, every, problems, mode), whatever `jobs`: each checkpoint is a
    pure function of the records so far, evaluated in this process (jobs=1) or in one of `jobs`
    spawned processes. `resume` names a curve JSON written before with the same settings; its
    checkpoints are kept as they are and only the missing ones are computed. `on_checkpoint`
    is called as each new checkpoint finishes (in finishing order) with all finished so far.
    """
    if every < 1 or problems < 1 or max_problems < 0:
        raise ReflexcError("--every and --problems must be at least 1 and --max-problems at least 0")
    if jobs < 1:
        raise ReflexcError(f"--jobs must be at least 1, not {jobs}")
    if mode not in MODES:
        raise ReflexcError(f"unknown curve mode {mode!r}; choose one of {', '.join(MODES)}")
    settings = curve_settings(spec, seed, every, problems, mode)
    done: dict[int, Checkpoint] = {}
    if resume is not None:
        kept_settings, kept = read_curve(resume)
        _check_resumable(resume, kept_settings, settings)
        done = {c.index: c for c in kept if c.training_problems <= max_problems}
    wanted = max_problems // every
    if len(done) >= wanted:
        return [done[i] for i in sorted(done)]

    cache: dict[int, Knowledge] = {}

    def knowledge_at(raw: list[RawTransition]) -> Knowledge:
        if len(raw) not in cache:
            cache.clear()
            cache[len(raw)] = compile_raw(spec, raw)
        return cache[len(raw)]

    references: tuple[Score, Score] | None = None
    kept_one = next(iter(done.values()), None)
    if kept_one is not None:
        references = (kept_one.random, kept_one.oracle)

    def finished(c: Checkpoint) -> None:
        done[c.index] = c
        if on_checkpoint is not None:
            on_checkpoint(c, [done[i] for i in sorted(done)])

    stream = training_problems(spec, seed, mode, every, knowledge_at)
    if jobs == 1:
        for index in range(1, wanted + 1):
            count, solved, raw = next(stream)
            if index in done:
                continue
            if references is None:
                references = reference_scores(spec, seed, problems)
            finished(
                _evaluate_checkpoint(
                    spec, _Task(index, count, solved, tuple(raw), seed, problems), references
                )
            )
        return [done[i] for i in sorted(done)]

    # spawn, not fork: a forked child would inherit the progress bar thread's locks (as parallel.py).
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init)
    try:
        ref_future: Future[tuple[Score, Score]] | None = None
        if references is None:
            ref_future = pool.submit(reference_scores, spec, seed, problems)
        pending: dict[Future[Checkpoint], int] = {}
        for index in range(1, wanted + 1):
            count, solved, raw = next(stream)
            if index in done:
                continue
            # The references go into every checkpoint; a worker cannot wait for them, so the
            # checkpoint is evaluated without and completed here when both have arrived.
            fut = pool.submit(
                _evaluate_checkpoint, spec, _Task(index, count, solved, tuple(raw), seed, problems), _NO_REFS
            )
            pending[fut] = index
            references = _drain(pending, ref_future, references, finished, block=False)
        while pending:
            references = _drain(pending, ref_future, references, finished, block=True)
    except BrokenProcessPool as exc:
        _stop(pool)
        raise ReflexcError(f"a curve worker process died ({exc})") from None
    except BaseException:
        _stop(pool)
        raise
    pool.shutdown(wait=True)
    return [done[i] for i in sorted(done)]


def _stop(pool: ProcessPoolExecutor) -> None:
    pool.shutdown(wait=False, cancel_futures=True)
    # The pool has no public way to stop a task under way; its workers are ours to end.
    for proc in list((getattr(pool, "_processes", None) or {}).values()):
        proc.terminate()


_EMPTY = Score(0, 0, 0.0, 0.0)
_NO_REFS = (_EMPTY, _EMPTY)


def _drain(
    pending: dict[Future[Checkpoint], int],
    ref_future: Future[tuple[Score, Score]] | None,
    references: tuple[Score, Score] | None,
    finished: Callable[[Checkpoint], None],
    block: bool,
) -> tuple[Score, Score] | None:
    """Hand on the checkpoints whose evaluation finished (once the references are known)."""
    if references is None and ref_future is not None:
        if not block and not ref_future.done():
            return None
        references = ref_future.result()
    if not pending:
        return references
    ready, _ = wait(list(pending), timeout=None if block else 0, return_when=FIRST_COMPLETED)
    for fut in sorted(ready, key=lambda f: pending[f]):
        del pending[fut]
        c = fut.result()
        assert references is not None
        finished(_with_references(c, references))
    return references


def _with_references(c: Checkpoint, references: tuple[Score, Score]) -> Checkpoint:
    return Checkpoint(
        c.index,
        c.training_problems,
        c.transitions,
        c.solved_in_training,
        c.complete,
        c.layers,
        c.learned,
        references[0],
        references[1],
        c.qlearning,
    )


# ---- the curve as files ------------------------------------------------------------------------


def curve_json(settings: CurveSettings, checkpoints: Sequence[Checkpoint]) -> str:
    """The curve file: the settings it was made with, then the checkpoints (what --resume reads)."""
    obj: dict[str, Any] = {
        "reflexc_curve": CURVE_FORMAT,
        "settings": asdict(settings),
        "checkpoints": [_checkpoint_obj(c) for c in checkpoints],
    }
    return json.dumps(obj, indent=2) + "\n"


def _checkpoint_obj(c: Checkpoint) -> dict[str, Any]:
    obj = asdict(c)
    for name in REFERENCES:
        obj[name]["success_rate"] = c.score(name).success_rate
    return obj


CSV_COLUMNS = (
    "checkpoint",
    "training_problems",
    "transitions",
    "solved_in_training",
    "complete",
    "layers",
) + tuple(
    f"{name}_{what}"
    for name in REFERENCES
    for what in ("solved", "problems", "success_rate", "mean_commands", "mean_movements")
)


def curve_csv(checkpoints: Sequence[Checkpoint]) -> str:
    """One row per checkpoint, one column group per controller (for spreadsheets and plots elsewhere)."""
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for c in checkpoints:
        row: list[object] = [
            c.index,
            c.training_problems,
            c.transitions,
            c.solved_in_training,
            int(c.complete),
            c.layers,
        ]
        for name in REFERENCES:
            s = c.score(name)
            row += [
                s.solved,
                s.problems,
                f"{s.success_rate:.4f}",
                f"{s.mean_commands:.2f}",
                f"{s.mean_movements:.2f}",
            ]
        writer.writerow(row)
    return out.getvalue()


def _score_from(obj: Any) -> Score:
    return Score(
        int(obj["solved"]), int(obj["problems"]), float(obj["mean_commands"]), float(obj["mean_movements"])
    )


def read_curve(path: str | Path) -> tuple[CurveSettings, list[Checkpoint]]:
    """A curve file back as its settings and checkpoints."""
    p = Path(path)
    try:
        obj = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ReflexcError(f"{p}: no curve file here to resume from") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ReflexcError(f"{p}: not a readable curve file ({exc})") from None
    if not isinstance(obj, dict) or obj.get("reflexc_curve") != CURVE_FORMAT:
        raise ReflexcError(f"{p}: not a reflexc curve file (format {CURVE_FORMAT})")
    try:
        settings = CurveSettings(**obj["settings"])
        checkpoints = [
            Checkpoint(
                int(c["index"]),
                int(c["training_problems"]),
                int(c["transitions"]),
                int(c["solved_in_training"]),
                bool(c["complete"]),
                int(c["layers"]),
                *(_score_from(c[name]) for name in REFERENCES),
            )
            for c in obj["checkpoints"]
        ]
    except (KeyError, TypeError, ValueError) as exc:
        raise ReflexcError(f"{p}: a curve file with a missing or malformed entry ({exc})") from None
    return settings, checkpoints


def _check_resumable(path: str | Path, kept: CurveSettings, wanted: CurveSettings) -> None:
    differ = [
        f"{name} {getattr(kept, name)!r} (now {getattr(wanted, name)!r})"
        for name in CurveSettings.__dataclass_fields__
        if getattr(kept, name) != getattr(wanted, name)
    ]
    if differ:
        raise ReflexcError(f"{path}: cannot resume a curve made with other settings: " + ", ".join(differ))


# ---- the picture -------------------------------------------------------------------------------

# Line styles that stay apart in greyscale print: the learned curve solid and dark, references
# dashed or dotted, as the paper's Fig. 14 keeps its one curve plain.
_STYLE: dict[str, dict[str, object]] = {
    "learned": {"color": "#17202a", "linestyle": "-", "marker": "o", "label": "learned (controller.py)"},
    "random": {"color": "#7f7f7f", "linestyle": ":", "marker": "x", "label": "uniformly random"},
    "oracle": {"color": "#1e8449", "linestyle": "--", "marker": "^", "label": "scripted, true state"},
    "qlearning": {"color": "#b03a2e", "linestyle": "-.", "marker": "s", "label": "tabular Q-learning"},
}


def _curve_figure(
    path: str | Path,
    height: float,
    xs: Sequence[int],
    series: Sequence[tuple[Sequence[Score], str]],
    xlabel: str,
) -> tuple[Path, Any, Any, Any]:
    """The two panels both curves draw: success (%) on top, movements per solved problem below,
    one line per (scores, _STYLE name) against `xs`. Returns (path, figure, top, bottom)."""
    from matplotlib.figure import Figure

    from reflexc.runs.render import FORMATS

    p = Path(path)
    if p.suffix.lower() not in FORMATS:
        raise ReflexcError(f"{p}: the curve is drawn as .svg or .png, not {p.suffix or 'no suffix'!r}")
    fig = Figure(figsize=(7.2, height))
    top, bottom = fig.subplots(2, 1, sharex=True)
    for scores, name in series:
        style = _STYLE[name]
        top.plot(xs, [100 * s.success_rate for s in scores], markersize=4, linewidth=1.2, **style)  # type: ignore[arg-type]
        # A controller that solved nothing has no mean: leave a gap rather than plot a 0.
        moves = [s.mean_movements if s.solved else float("nan") for s in scores]
        bottom.plot(xs, moves, markersize=4, linewidth=1.2, **style)  # type: ignore[arg-type]
    top.set_ylabel("problems solved (%)")
    top.set_ylim(-3, 103)
    top.grid(True, linewidth=0.3)
    bottom.set_ylabel("movements per solved problem")
    bottom.set_xlabel(xlabel)
    bottom.set_ylim(bottom=0)
    bottom.grid(True, linewidth=0.3)
    return p, fig, top, bottom


def plot_curve(checkpoints: Sequence[Checkpoint], path: str | Path, title: str | None = None) -> Path:
    """Fig. 14 style: success rate, and mean movements per solved problem, against training transitions.

    Written atomically as .png or .svg (by suffix), with bytes that depend only on the checkpoints.
    """
    from reflexc.runs.render import save_figure

    series = [([c.score(name) for c in checkpoints], name) for name in REFERENCES]
    xs = [c.transitions for c in checkpoints]
    p, fig, top, _ = _curve_figure(path, 5.6, xs, series, "training transitions (records)")
    top.legend(loc="center right", fontsize=7, frameon=False)
    if title:
        top.set_title(title, fontsize=9)
    return save_figure(fig, p, creator="reflexc.runs.curve")


@dataclass(frozen=True)
class LoopPoint:
    """One re-learning of `reflexc learn`, measured: the controller emitted then, on fresh problems."""

    spent: int  # transitions made so far, discarded ones included
    kept: int  # transitions the knowledge was learned from
    faulty: bool  # whether the robot had its fault by then
    learned: Score


def loop_curve_json(points: Sequence[LoopPoint]) -> str:
    rows = [
        {**asdict(p), "learned": {**asdict(p.learned), "success_rate": p.learned.success_rate}}
        for p in points
    ]
    return json.dumps({"reflexc_loop_curve": CURVE_FORMAT, "points": rows}, indent=1) + "\n"


def plot_loop_curve(
    points: Sequence[LoopPoint], path: str | Path, fault_at: int | None = None, restarts: Sequence[int] = ()
) -> Path:
    """Success and movements per solved problem of each re-learned controller, against the
    transitions made so far; the fault (if any) and every discarding of the data marked."""
    from reflexc.runs.render import save_figure

    xs = [q.spent for q in points]
    series = [([q.learned for q in points], "learned")]
    p, fig, top, bottom = _curve_figure(path, 5.0, xs, series, "transitions made (reflexc learn)")
    for ax in (top, bottom):
        if fault_at is not None:
            ax.axvline(fault_at, color="#b03a2e", linestyle="--", linewidth=1)
        for x in restarts:
            ax.axvline(x, color="#ca6f1e", linestyle=":", linewidth=1)
    marks = ["each point: the controller.py re-learned then, on fresh problems"]
    if fault_at is not None:
        marks.append("dashed: fault applied")
    if restarts:
        marks.append("dotted: data discarded")
    top.set_title("; ".join(marks), fontsize=8)
    return save_figure(fig, p, creator="reflexc.runs.curve")
