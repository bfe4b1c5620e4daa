"""`reflexc check`: a spec parsed and checked, and what it says as rich tables (built without printing)."""

from __future__ import annotations

import argparse
from typing import Any

from rich.table import Table
from rich.text import Text

from reflexc.cli.console import note, out
from reflexc.cli.options import add_robot_options
from reflexc.errors import MissingExtra
from reflexc.ir import Pattern
from reflexc.spec import load_spec
from reflexc.spec.model import CONTINUOUS, HIGH, LIMITS, PARAMETERS, Sensor, Spec


def summary_renderables(spec: Spec, all_parameters: bool = False) -> list[object]:
    """Tables of the spec's sensors, actions and events, its goal and givens, and the parameters
    the spec sets (every parameter in force with `all_parameters`)."""
    title = Text.assemble((spec.name, "bold"), f"  {spec.description}" if spec.description else "")
    out: list[object] = [title, Text(f"{spec.source_path}  sha256 {spec.source_sha256[:12]}", style="dim")]
    out.append(_sensors(spec))
    out.append(_actions(spec))
    if spec.events:
        out.append(_events(spec))
    out.append(Text.assemble(("goal: ", "bold"), str(spec.goal)))
    if spec.givens:
        out.append(_givens(spec))
    out.append(_parameters(spec, all_parameters))
    if spec.simulator is not None:
        settings = ", ".join(f"{k} = {v}" for k, v in spec.simulator.settings.items())
        out.append(Text.assemble(("simulator: ", "bold"), spec.simulator.name, f"  {settings}"))
    return out


def _domain(sensor: Sensor) -> str:
    if sensor.kind == CONTINUOUS:
        return f"continuous: {', '.join(map(str, sensor.domain))}"
    if sensor.value_names:
        return f"{sensor.kind}: " + ", ".join(f"{v}={n}" for v, n in sensor.value_names.items())
    if len(sensor.domain) > 2:
        return f"{sensor.kind}: {sensor.domain[0]}..{sensor.domain[-1]}"
    return f"{sensor.kind}: {', '.join(map(str, sensor.domain))}"


def _quantization(sensor: Sensor) -> str:
    q = sensor.quantization
    if q is None:
        return ""
    if q.kind == "sign":
        return f"sign, dead band {q.deadband:g}"
    edges = [f"{label} below {t:g}" for label, t in zip(q.labels, q.thresholds)]
    return "bins: " + ", ".join(edges + [f"{q.labels[-1]} otherwise"])


def _sensors(spec: Spec) -> Table:
    table = Table(title="sensors (g = goal sensor, h = history sensor)", title_justify="left")
    for column in ("", "#", "name", "kind / domain", "quantization", "unit", "description"):
        table.add_column(column, overflow="fold")
    for s in spec.sensors:
        marks = ("g" if s.goal else "") + ("h" if s.history else "")
        index = "" if s.index is None else str(s.index)
        table.add_row(marks, index, s.name, _domain(s), _quantization(s), s.unit, s.description)
    return table


def _transition(pre: Pattern, post: Pattern) -> str:
    return f"{pre}  ->  {post if post.literals else 'nothing changes'}"


def _actions(spec: Spec) -> Table:
    table = Table(title="actions", title_justify="left")
    for column in ("name", "level", "known transition (pre -> post)", "description"):
        table.add_column(column, overflow="fold")
    for a in spec.actions:
        known = _transition(a.transition.pre, a.transition.post) if a.transition else "learned from logs"
        table.add_row(a.name, "high" if a.level == HIGH else "low", known, a.description)
    return table


def _events(spec: Spec) -> Table:
    table = Table(title="events", title_justify="left")
    for column in ("name", "transition (pre -> post)", "description"):
        table.add_column(column, overflow="fold")
    for e in spec.events:
        table.add_row(e.name, _transition(e.transition.pre, e.transition.post), e.description)
    return table


def _givens(spec: Spec) -> Table:
    table = Table(title="givens (designer knowledge)", title_justify="left")
    table.add_column("kind", overflow="fold")
    table.add_column("statement", overflow="fold")
    for g in spec.givens:
        if g.kind == "selector":
            text = f"{g.selector} selects {', '.join(g.targets)}"
        elif g.kind == "invariant":
            text = f"{g.effect} whenever {g.condition}"
        else:
            text = f"{g.action} achieves {g.effect} only when {g.condition}"
        table.add_row(g.kind, text)
    return table


def _parameters(spec: Spec, everything: bool = False) -> Table | Text:
    """The parameters the spec sets, or with `everything` all those in force; the rest keep
    their defaults, which `reflexc check --all` lists."""
    resolved = spec.parameters.resolved()
    names = [n for n in resolved if everything or n in spec.parameters.values]
    rest = len(resolved) - len(names)
    if not names:
        return Text(f"learning parameters: all {len(resolved)} at their defaults (--all lists them)")
    title = "learning parameters in force" if everything else "learning parameters the spec sets"
    if rest:
        title += f" (the other {rest} at their defaults; --all lists them)"
    table = Table(title=title, title_justify="left")
    for column in ("parameter", "value", "", "allowed", "meaning"):
        table.add_column(column, overflow="fold")
    for name in names:
        source = "spec" if name in spec.parameters.values else "default"
        allowed = LIMITS[name].text() or ("true, false" if isinstance(resolved[name], bool) else "")
        table.add_row(name, _spelled(resolved[name]), source, allowed, PARAMETERS[name][1])
    return table


def _spelled(value: object) -> str:
    """A parameter value as a spec would spell it."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def robot_table(cls: Any) -> Table:
    """What a robot declares: its settings (with defaults) and faults."""
    table = Table(title=f"robot {cls.NAME}: settings and faults", title_justify="left")
    for column in ("", "name", "default", "meaning"):
        table.add_column(column, overflow="fold")
    for name, setting in cls.SETTINGS.items():
        table.add_row("setting", Text(name), Text(str(setting.default)), Text(setting.doc))
    for name, what in getattr(cls, "FAULTS", {}).items():
        table.add_row("fault", Text(name), "", Text(what))
    return table


def cmd_check(args: argparse.Namespace) -> int:
    from reflexc.robots.registry import check_robot

    spec = load_spec(args.spec)
    for renderable in summary_renderables(spec, getattr(args, "all", False)):
        out.print(renderable)
    if spec.simulator is not None or args.robot is not None:
        try:
            cls = check_robot(spec, args.robot)
        except MissingExtra as exc:
            note(f"the robot is not checked: {exc.message}")
        else:
            out.print(robot_table(cls))
    out.print(f"{args.spec}: ok", style="green")
    return 0


def add_commands(sub: Any) -> None:
    """Register `check` on the `reflexc` subparsers object."""
    p = sub.add_parser(
        "check",
        help="parse and check a .rfx spec, print its summary",
        description=(
            "Parse and check a .rfx spec and print what it declares: sensors, actions, events, the "
            "goal, the givens, the learning parameters it sets (--all: every parameter in force) and "
            "its robot's settings and faults. Errors name the file, line and column. "
            "See docs/reference/spec-language.md."
        ),
    )
    p.add_argument("spec", help="the .rfx spec file")
    p.add_argument("--all", action="store_true", help="list every learning parameter in force, defaults too")
    add_robot_options(p, fault=False)
    p.set_defaults(func=cmd_check)
