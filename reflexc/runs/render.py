"""Pictures of one rover episode in the style of the paper's Figs. 15, 16 and 18 (matplotlib)."""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Union

from reflexc.errors import ReflexcError, need_extra

need_extra("plots", "drawing pictures", "matplotlib")

# These imports follow the check on purpose: without the extra they would fail with a traceback.
import matplotlib  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Circle, FancyArrow, Patch, Polygon, Rectangle  # noqa: E402

from reflexc.robots.rover.planner import Obstacle  # noqa: E402
from reflexc.robots.rover.rover import MapMark  # noqa: E402
from reflexc.robots.rover.world import ROVER_LENGTH, ROVER_WIDTH, Problem  # noqa: E402

if TYPE_CHECKING:
    from reflexc.runs.evaluate import Episode, Policy
    from reflexc.spec.model import Spec

Pose = tuple[float, float, float]
# One panel of a side-by-side picture: what `record_episode` returns, or a title instead of the Episode.
Panel = tuple[Problem, Sequence[Pose], Sequence[MapMark], Union[str, "Episode", None]]

FORMATS = {".svg": "svg", ".png": "png"}

# Colours chosen to stay apart in greyscale print too: known obstacles dark and filled, unknown
# ones only outlined and hatched, as in the paper where the rover's map and the world differ.
_KNOWN = "#7f7f7f"
_UNKNOWN = "#b03a2e"
_MARK = "#e67e22"
_PATH = "#2471a3"
_TRAJ = "#17202a"
_BALL = "#f1c40f"
_GOAL = "#1e8449"

# The legend order, label by label; draw_episode adds each label once, whatever the episode shows.
LABELS = (
    "wall (not on map)",
    "known obstacle (on map)",
    "unknown obstacle",
    "touch mark (WO)",
    "planned path (PP)",
    "subgoal",
    "trajectory",
    "start",
    "end",
    "ball",
    "goal",
)


def _obstacle_patch(obs: Obstacle, **style: object) -> Patch:
    if obs.kind == "circle":
        return Circle(obs.points[0], obs.radius, **style)  # type: ignore[arg-type]
    return Polygon(list(obs.points), closed=True, **style)  # type: ignore[arg-type]


def _rover_outline(pose: Pose, **style: object) -> Polygon:
    """The rover's 0.30 m x 0.20 m body at `pose`."""
    x, y, h = pose
    c, s = math.cos(h), math.sin(h)
    hl, hw = ROVER_LENGTH / 2, ROVER_WIDTH / 2
    corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in corners], closed=True, **style)  # type: ignore[arg-type]


def _heading_arrow(pose: Pose, color: str) -> FancyArrow:
    x, y, h = pose
    length = ROVER_LENGTH * 0.9
    return FancyArrow(
        x, y, length * math.cos(h), length * math.sin(h), width=0.012, head_width=0.06, color=color, zorder=6
    )


def outcome_text(episode: Episode) -> str:
    """One line saying how an episode ended, for titles and the command line."""
    if episode.solved:
        return f"solved in {episode.commands} commands ({episode.movements} movements)"
    return f"not solved ({episode.reason}) after {episode.commands} commands ({episode.movements} movements)"


def draw_episode(
    ax: Axes,
    problem: Problem,
    trajectory: Sequence[Pose],
    marks: Sequence[MapMark],
    title: str | None = None,
    legend: bool = True,
) -> None:
    """Draw one episode onto `ax`: field, obstacles, ball, goal, planned paths, trajectory, touch marks.

    Every artist gets a `gid` ("known-obstacle-0", "trajectory", ...) so that it can be found in
    an SVG by id. Labels come from LABELS, each once, so the legend does not repeat itself.
    """
    used: set[str] = set()

    def label(name: str) -> str:
        if name in used:
            return "_nolegend_"
        used.add(name)
        return name

    f = problem.field
    ax.add_patch(
        Rectangle((0, 0), f, f, fill=False, lw=3, ec="#4d4d4d", zorder=1, label=label(LABELS[0]), gid="walls")
    )
    for i, obs in enumerate(problem.known):
        ax.add_patch(
            _obstacle_patch(
                obs,
                fc=_KNOWN,
                ec="black",
                lw=0.8,
                zorder=2,
                label=label(LABELS[1]),
                gid=f"known-obstacle-{i}",
            )
        )
    for i, obs in enumerate(problem.unknown):
        ax.add_patch(
            _obstacle_patch(
                obs,
                fill=False,
                hatch="////",
                ec=_UNKNOWN,
                lw=1.2,
                zorder=2,
                label=label(LABELS[2]),
                gid=f"unknown-obstacle-{i}",
            )
        )
    touches = [m for m in marks if m.kind == "touch"]
    for i, m in enumerate(touches):
        ax.add_patch(
            Circle(
                m.point,
                m.radius,
                fc=_MARK,
                ec=_MARK,
                alpha=0.55,
                lw=0.8,
                zorder=3,
                label=label(LABELS[3]),
                gid=f"touch-mark-{i}",
            )
        )
    subgoals = [m for m in marks if m.kind == "subgoal"]
    for i, m in enumerate(subgoals):
        if len(m.path) >= 2:
            ax.plot(
                [q[0] for q in m.path],
                [q[1] for q in m.path],
                ls=":",
                lw=1.1,
                color=_PATH,
                zorder=4,
                label=label(LABELS[4]),
                gid=f"plan-{i}",
            )
        ax.plot(
            [m.point[0]],
            [m.point[1]],
            ls="none",
            marker="D",
            ms=4,
            mfc="white",
            mec=_PATH,
            zorder=5,
            label=label(LABELS[5]),
            gid=f"subgoal-{i}",
        )
    if trajectory:
        ax.plot(
            [p[0] for p in trajectory],
            [p[1] for p in trajectory],
            ls="-",
            lw=1.4,
            color=_TRAJ,
            zorder=5,
            label=label(LABELS[6]),
            gid="trajectory",
        )
        start = trajectory[0]
        ax.add_patch(
            _rover_outline(start, fc="white", ec=_TRAJ, lw=1.2, zorder=6, label=label(LABELS[7]), gid="start")
        )
        ax.add_patch(_heading_arrow(start, _TRAJ))
        if len(trajectory) > 1:
            ax.add_patch(
                _rover_outline(
                    trajectory[-1],
                    fill=False,
                    ec=_TRAJ,
                    ls="--",
                    lw=1.0,
                    zorder=6,
                    label=label(LABELS[8]),
                    gid="end",
                )
            )
    ax.plot(
        [problem.ball[0]],
        [problem.ball[1]],
        ls="none",
        marker="o",
        ms=9,
        mfc=_BALL,
        mec="black",
        zorder=7,
        label=label(LABELS[9]),
        gid="ball",
    )
    ax.plot(
        [problem.goal[0]],
        [problem.goal[1]],
        ls="none",
        marker="*",
        ms=15,
        mfc=_GOAL,
        mec="black",
        zorder=7,
        label=label(LABELS[10]),
        gid="goal",
    )
    pad = 0.15  # touch marks of walls lie just outside the field
    ax.set_xlim(-pad, f + pad)
    ax.set_ylim(-pad, f + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.tick_params(labelsize=7)
    if title:
        ax.set_title(title, fontsize=9)
    if legend:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)


def save_figure(fig: Figure, path: str | os.PathLike[str], creator: str = "reflexc.runs.render") -> Path:
    """Save `fig` as .svg or .png, whole or not at all, with bytes that depend only on what was drawn."""
    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise ReflexcError(f"{p}: pictures are written as .svg or .png, not {p.suffix or 'no suffix'!r}")
    # Without these the SVG carries a date and random element ids, and the PNG matplotlib's
    # version: identical episodes would give different files.
    metadata: dict[str, str | None] = (
        {"Date": None, "Creator": creator} if fmt == "svg" else {"Software": creator}
    )
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".part", dir=p.parent)
    try:
        with (
            os.fdopen(fd, "wb") as handle,
            matplotlib.rc_context({"svg.hashsalt": "reflexc", "svg.fonttype": "none"}),
        ):
            fig.savefig(handle, format=fmt, metadata=metadata, bbox_inches="tight", dpi=110)
        os.chmod(tmp, 0o644)  # mkstemp makes it private; a picture is for sharing
        os.replace(tmp, p)
    except BaseException:
        os.unlink(tmp)
        raise
    return p


def _title(value: str | Episode | None) -> str | None:
    if value is None or isinstance(value, str):
        return value
    return f"problem {value.seed}: {outcome_text(value)}"


def render_episode(
    problem: Problem,
    trajectory: Sequence[Pose],
    marks: Sequence[MapMark],
    path: str | os.PathLike[str],
    title: str | None = None,
) -> Path:
    """Write one episode's picture to `path` (.svg or .png, chosen by suffix), atomically."""
    fig = Figure(figsize=(6.4, 4.6))
    ax = fig.add_subplot()
    draw_episode(ax, problem, trajectory, marks, title)
    return save_figure(fig, path)


def render_side_by_side(episodes: Sequence[Panel], path: str | os.PathLike[str]) -> Path:
    """Fig. 16 style: several episodes in a row (e.g. the same problem under two controllers), one legend.

    Each entry is (problem, trajectory, marks, title), where the title may also be the `Episode`
    that `record_episode` returns; it then says how that episode ended.
    """
    if not episodes:
        raise ReflexcError("render_side_by_side needs at least one episode")
    n = len(episodes)
    fig = Figure(figsize=(3.6 * n + 1.8, 4.0))
    axes = fig.subplots(1, n, squeeze=False)[0]
    for i, (ax, (problem, trajectory, marks, title)) in enumerate(zip(axes, episodes)):
        draw_episode(ax, problem, trajectory, marks, _title(title), legend=i == n - 1)
    return save_figure(fig, path)


def record_episode(
    spec: Spec, policy: Policy, seed: int, settings: dict[str, object] | None = None
) -> tuple[Problem, list[Pose], list[MapMark], Episode]:
    """Run `policy` on the problem of `seed` (a problem seed) and keep what a picture needs.

    The settings default to the spec's own `simulator rover` block, as in `reflexc evaluate`.
    """
    # Imported here: the runs package builds on the simulator, not the other way round, and a
    # module-level import would tie reflexc.robots.rover to it.
    from reflexc.robots.rover.rover import RoverSim
    from reflexc.runs.evaluate import run_episode

    sim = RoverSim(spec, settings)
    episode = run_episode(spec, sim, policy, seed)
    return sim.problem, list(sim.trajectory), list(sim.marks), episode
