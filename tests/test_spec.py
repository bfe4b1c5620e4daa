"""The spec language on good input: rover.rfx and thermostat.rfx parse into the expected model."""

from __future__ import annotations

import dataclasses
import hashlib
import io
from pathlib import Path

import pytest
from rich.console import Console
from rich.table import Table

from reflexc.cli.check import summary_renderables
from reflexc.ir import ANY, EQ, IN, NE, UNCHANGED, Literal, Pattern, Quantization
from reflexc.spec import load_spec, parse_spec
from reflexc.spec.model import BOOL, CONTINUOUS, DISCRETE, HIGH, LIMITS, LOW, PARAMETERS, Spec

ROOT = Path(__file__).resolve().parent.parent
ROVER = ROOT / "specs" / "rover.rfx"
THERMOSTAT = ROOT / "specs" / "thermostat.rfx"

HEAD = (
    'robot bot "a test robot"\nsensor door: bool\nsensor angle: continuous sign deadband 0.1\naction push\n'
)


@pytest.fixture(scope="module")
def rover() -> Spec:
    return load_spec(ROVER)


def test_rover_header_and_source(rover: Spec) -> None:
    assert rover.name == "rover"
    assert rover.description.startswith("Fetches a ball")
    assert rover.source_path == str(ROVER)
    assert rover.source_sha256 == hashlib.sha256(ROVER.read_bytes()).hexdigest()


def test_rover_sensors(rover: Spec) -> None:
    assert rover.sensor_names == (
        "prev_move",
        "tactile",
        "ball_carried",
        "target_reachable",
        "map_updated",
        "target_angle",
        "target_distance",
        "rotate_free",
        "at_goal",
    )
    assert [s.index for s in rover.sensors] == list(range(9))
    assert [s.name for s in rover.sensors if s.goal] == [
        "ball_carried",
        "target_reachable",
        "map_updated",
        "at_goal",
    ]

    prev = rover.sensor("prev_move")
    assert prev.kind == DISCRETE and prev.history and not prev.goal
    assert prev.domain == (0, 1, 2, 3, 4)
    assert prev.value_names == {0: "none", 1: "TL", 2: "TR", 3: "MF", 4: "MB"}
    assert prev.description.startswith("the last low-level movement")  # description on the next line

    tactile = rover.sensor("tactile")
    assert tactile.kind == DISCRETE and tactile.domain == tuple(range(-1, 9))

    assert rover.sensor("ball_carried").kind == BOOL
    assert rover.sensor("ball_carried").domain == (0, 1)

    angle = rover.sensor("target_angle")
    assert angle.kind == CONTINUOUS and angle.unit == "m"
    assert angle.quantization == Quantization(kind="sign", deadband=0.1)
    assert angle.domain == ("-", "0", "+")

    distance = rover.sensor("target_distance")
    assert distance.quantization == Quantization(kind="bins", thresholds=(0.15,), labels=("0", "+"))
    assert distance.domain == ("0", "+")
    assert distance.to_ir().quantize(0.1) == "0" and distance.to_ir().quantize(0.2) == "+"


def test_rover_actions(rover: Spec) -> None:
    assert rover.action_names == ("TL", "TR", "MF", "MB", "WO", "PP", "PB")
    assert [a.level for a in rover.actions] == [LOW] * 4 + [HIGH] * 3
    assert all(rover.action(n).transition is None for n in ("TL", "TR", "MF", "MB"))
    pp = rover.action("PP").transition
    assert pp is not None
    assert pp.pre == Pattern(
        (
            Literal("target_reachable", EQ, (1,)),
            Literal("map_updated", EQ, (0,)),
            Literal("tactile", EQ, (0,)),
        )
    )
    assert pp.post == Pattern(
        (
            Literal("target_reachable", EQ, (0,)),
            Literal("target_angle", ANY),
            Literal("target_distance", ANY),
        )
    )
    pb = rover.action("PB").transition
    assert pb is not None
    # A continuous sensor's `0` is its class label, not the integer.
    assert pb.pre.get("target_distance") == Literal("target_distance", EQ, ("0",))
    assert pb.pre.get("ball_carried") == Literal("ball_carried", EQ, (1,))


def test_rover_collision_event(rover: Spec) -> None:
    (collision,) = rover.events
    assert collision.name == "collision"
    assert collision.transition.pre == Pattern((Literal("tactile", EQ, (0,)),))
    assert collision.transition.post.get("tactile") == Literal("tactile", IN, tuple(range(1, 9)))
    assert collision.transition.post.get("target_reachable") == Literal("target_reachable", EQ, (1,))
    assert collision.transition.post.get("map_updated") == Literal("map_updated", EQ, (1,))
    assert collision.transition.post.get("rotate_free") == Literal("rotate_free", EQ, (1,))
    assert collision.transition.post.get("at_goal") is None


def test_rover_goal_givens_parameters_simulator(rover: Spec) -> None:
    assert rover.goal == Pattern((Literal("ball_carried", EQ, (0,)), Literal("at_goal", EQ, (0,))))
    selector, invariant, achieves = rover.givens
    assert achieves.kind == "achieves" and achieves.action == "MF"
    assert achieves.effect == Literal("target_distance", EQ, ("0",))
    assert achieves.condition == Pattern(
        (
            Literal("target_angle", EQ, ("0",)),
            Literal("target_reachable", EQ, (0,)),
            Literal("tactile", EQ, (0,)),
        )
    )
    assert selector.kind == "selector" and selector.selector == "ball_carried"
    assert selector.targets == ("target_angle", "target_distance", "target_reachable")
    assert invariant.kind == "invariant"
    assert invariant.effect == Literal("at_goal", EQ, (0,))
    assert invariant.condition == Pattern(
        (Literal("ball_carried", EQ, (0,)), Literal("target_distance", EQ, ("0",)))
    )
    params = rover.parameters
    assert params["generalizer"] == "contrast"
    assert params["min_support"] == 10
    assert params["rate_ratio"] == 2.0 and isinstance(params["rate_ratio"], float)
    assert params["relearn_on_discrepancy"] is True
    assert params["fallback"] == "MB"
    assert set(params.resolved()) == set(PARAMETERS)
    assert rover.simulator is not None and rover.simulator.name == "rover"
    assert rover.simulator.settings == {
        "field": 3.0,
        "known_obstacles": 2,
        "unknown_obstacles": 2,
        "tick_cap": 300,
        "step_budget": 200,
    }


def test_positions_point_at_names(rover: Spec) -> None:
    pos = rover.sensor("target_angle").position
    assert pos is not None and pos.file == str(ROVER)
    line = ROVER.read_text().split("\n")[pos.line - 1]
    assert line[pos.column - 1 :].startswith("target_angle")


def test_thermostat_parses() -> None:
    spec = load_spec(THERMOSTAT)
    assert spec.name == "thermostat"
    too_cold, too_hot = spec.sensor("too_cold"), spec.sensor("too_hot")
    assert too_cold.quantization == Quantization(kind="bins", thresholds=(19.5,), labels=("yes", "no"))
    assert too_hot.quantization == Quantization(kind="bins", thresholds=(22.5,), labels=("no", "yes"))
    assert too_cold.goal and too_cold.index is None and too_cold.unit == "degC"
    assert spec.goal.get("too_cold") == Literal("too_cold", EQ, ("no",))
    assert spec.goal.get("window_closed") == Literal("window_closed", EQ, (0,))
    assert spec.sensor("last_command").history
    (achieves,) = spec.givens
    assert achieves.kind == "achieves" and achieves.action == "cool"
    assert achieves.effect == Literal("too_hot", EQ, ("no",))
    assert achieves.condition.get("heater") == Literal("heater", EQ, (0,))  # `off`, by its name
    assert spec.parameters["fallback"] == ""  # no learning block: every parameter is its default
    assert spec.parameters["rate_ratio"] == PARAMETERS["rate_ratio"][0]
    assert spec.simulator is not None and spec.simulator.name == "thermostat"


def test_parse_spec_and_load_spec_agree(rover: Spec) -> None:
    again = parse_spec(ROVER.read_text(encoding="utf-8"), str(ROVER))
    assert again == rover


def test_every_literal_form_and_value_names() -> None:
    spec = parse_spec(
        HEAD + "sensor mode: discrete {0 = idle, 1 = busy, 2 = broken}\n"
        "action fix {\n"
        "    post { mode = idle, angle = ** , door = *, }\n"  # post first and a trailing comma
        "    pre  { mode != idle, angle in {-, +}, door in {0, 1} }\n"
        "}\n"
        "goal { mode = 0 }\n"
    )
    fix = spec.action("fix").transition
    assert fix is not None
    assert fix.pre.literals == (
        Literal("mode", NE, (0,)),
        Literal("angle", IN, ("-", "+")),
        Literal("door", IN, (0, 1)),
    )
    assert fix.post.literals == (
        Literal("mode", EQ, (0,)),
        Literal("angle", UNCHANGED),
        Literal("door", ANY),
    )


def test_given_achieves() -> None:
    spec = parse_spec(HEAD + "given push achieves door = 0 only when { angle = 0 }\ngoal { door = 0 }\n")
    (given,) = spec.givens
    assert given == dataclasses.replace(given, kind="achieves", action="push")
    assert given.effect == Literal("door", EQ, (0,))
    assert given.condition == Pattern((Literal("angle", EQ, ("0",)),))
    assert given.position is not None and given.position.line == 5


def test_strings_comments_and_layout() -> None:
    spec = parse_spec(
        'robot bot\n  "say \\"hi\\"\\n\\ttwice \\\\ done"   # a comment after a string\n'
        "sensor #12 door: bool history #\n"
        '    "next-line description"\n'
        "action push action pull\n"
        "goal{door=0}"
    )
    assert spec.description == 'say "hi"\n\ttwice \\ done'
    door = spec.sensor("door")
    assert door.index == 12 and door.history and door.description == "next-line description"
    assert spec.action_names == ("push", "pull")


def test_keywords_are_usable_as_names_where_unambiguous() -> None:
    spec = parse_spec(
        "robot bot\nsensor goal: bool\nsensor pre: continuous bins { below below 1, post }\n"
        "action sensor\ngoal { goal = 0, pre = below }\n"
    )
    assert spec.sensor_names == ("goal", "pre")
    assert spec.sensor("pre").domain == ("below", "post")


def test_int_where_float_expected_becomes_float() -> None:
    spec = parse_spec(HEAD + "goal { door = 0 }\nlearning { rate_ratio = 3 restart_fraction = 1e-1 }\n")
    assert spec.parameters["rate_ratio"] == 3.0 and isinstance(spec.parameters["rate_ratio"], float)
    assert spec.parameters["restart_fraction"] == pytest.approx(0.1)


def test_goal_reachable_through_known_transitions_without_low_level_actions() -> None:
    spec = parse_spec(
        "robot bot\nsensor door: bool\nsensor lamp: discrete 0..2\n"
        "action shut { pre { door = 1 } post { door = 0, lamp != 0 } }\n"
        "goal { door = 0, lamp in {1, 2} }\n"
    )
    assert spec.actions[0].level == HIGH


def _no_foreign_types(value: object, seen: set[int]) -> None:
    if id(value) in seen:
        return
    seen.add(id(value))
    assert not type(value).__module__.startswith("lark"), type(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            _no_foreign_types(getattr(value, f.name), seen)
    elif isinstance(value, (tuple, list, set, frozenset)):
        for item in value:
            _no_foreign_types(item, seen)
    elif isinstance(value, dict):
        for k, v in value.items():
            _no_foreign_types(k, seen)
            _no_foreign_types(v, seen)
    elif isinstance(value, str):
        assert type(value) is str  # a lark Token is a str subclass


def test_no_lark_types_leak(rover: Spec) -> None:
    _no_foreign_types(rover, set())
    _no_foreign_types(load_spec(THERMOSTAT), set())


def test_summary_renderables_is_pure_and_complete(rover: Spec, capsys: pytest.CaptureFixture[str]) -> None:
    renderables = summary_renderables(rover)
    assert capsys.readouterr().out == ""
    assert sum(isinstance(r, Table) for r in renderables) >= 4
    console = Console(file=io.StringIO(), width=200, color_system=None)
    for r in renderables:
        console.print(r)
    text = console.file.getvalue()  # type: ignore[attr-defined]
    for fragment in (
        "target_distance",
        "0 below 0.15",
        "sign, dead band 0.1",
        "target_reachable=1, map_updated=0, tactile=0  ->  target_reachable=0",
        "collision",
        "ball_carried=0, at_goal=0",
        "ball_carried selects target_angle",
        "fallback",
        '"MB"',
    ):
        assert fragment in text, fragment


def test_docs_parameter_table_matches_the_model() -> None:
    docs = (ROOT / "docs" / "reference" / "spec-language.md").read_text(encoding="utf-8")
    rows = {}
    for line in docs.split("\n"):
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 5 and cells[0].startswith("`") and cells[0].strip("`") in PARAMETERS:
            rows[cells[0].strip("`")] = (cells[2].strip("`"), cells[3], cells[4])
    assert set(rows) == set(PARAMETERS)
    for name, (default, meaning) in PARAMETERS.items():
        shown = "true" if default is True else "false" if default is False else default
        shown = f'"{default}"' if isinstance(default, str) else str(shown)
        limits = LIMITS[name]
        values = 'a declared action or `""`' if limits.action else (limits.text() or "true, false")
        assert rows[name] == (shown, values, meaning), name
