"""`reflexc inspect` and `reflexc explain` on a toy-compiled directory, held to the in-memory Executor."""

from __future__ import annotations

import argparse
import io
import itertools
import json
from pathlib import Path

import pytest
from rich.console import Console

from reflexc.cli import review as commands
from reflexc.errors import ReflexcError
from reflexc.ir import EQ, Layer, Leaf, Literal, Network, Pattern, SensorIR, Tree, tree_size
from reflexc.pipeline import compile_records
from reflexc.plan import explain as explaining
from reflexc.plan.executor import Executor
from reflexc.plan.network import Knowledge
from reflexc.plan.store import knowledge_to_json
from tests.toy import toy_records, toy_spec

# Every toy state: prev, bump, angle, distance.
TOY_STATES = list(itertools.product((0, 1, 2, 3, 4), (0, 1), ("-", "0", "+"), ("0", "+")))


@pytest.fixture(scope="module")
def knowledge() -> Knowledge:
    return compile_records(toy_spec(fallback="MB"), toy_records(600, 1))


@pytest.fixture(scope="module")
def compiled(knowledge: Knowledge, tmp_path_factory: pytest.TempPathFactory) -> Path:
    directory = tmp_path_factory.mktemp("toy")
    (directory / "knowledge.json").write_text(knowledge_to_json(knowledge), encoding="utf-8")
    return directory


@pytest.fixture
def printed(monkeypatch: pytest.MonkeyPatch) -> io.StringIO:
    """What the commands print, on a console wide enough that no table cell wraps."""
    buffer = io.StringIO()
    monkeypatch.setattr(commands, "out", Console(file=buffer, width=300, color_system=None))
    return buffer


def state_arg(state: tuple[object, ...]) -> str:
    return ",".join(f"{name}={value}" for name, value in zip(("prev", "bump", "angle", "distance"), state))


def explain(directory: Path, **options: object) -> int:
    args = {"dir": str(directory), "state": None, "readings": None, "json": False} | options
    return commands.cmd_explain(argparse.Namespace(**args))


def test_the_toy_network_has_the_layers_of_the_semantics_page(knowledge: Knowledge) -> None:
    # The tests below would prove little on a degenerate network.
    assert [layer.name for layer in knowledge.network.layers] == [
        "achieve distance=0",
        "achieve angle=0",
        "achieve bump=0",
    ]
    assert all(layer.tree is not None for layer in knowledge.network.layers)


def test_inspect_prints_every_layer_tree_node_and_the_chain(
    compiled: Path, knowledge: Knowledge, printed: io.StringIO
) -> None:
    assert commands.cmd_inspect(argparse.Namespace(dir=str(compiled))) == 0
    text = printed.getvalue()
    lines = text.splitlines()
    for layer in knowledge.network.layers:
        assert layer.tree is not None
        size = tree_size(layer.tree.root)
        row = [
            line
            for line in lines
            if f"│ {layer.index} " in line and layer.name in line and f"tree ({size} node" in line
        ]
        assert len(row) == 1, f"no table row for {layer.name}"
        assert str(layer.condition) in row[0] and f" {layer.subgoal} " in row[0]
        assert f"layer {layer.index}: {layer.name} (tree for {layer.tree.pattern}," in text
        stack = [layer.tree.root]
        while stack:
            node = stack.pop()
            assert f"#{node.node_id}" in text
            if isinstance(node, Leaf):
                label = node.action or "no action needed"
                assert any(label in line and f"({node.successes}/{node.samples}" in line for line in lines)
            else:
                stack += [child for _, child in node.branches] + [node.default]
    steps = knowledge.chain.steps
    assert f"chain: complete, {len(steps)} steps" in text
    for i, step in enumerate(steps):
        assert (
            f"{i}. {step.literal} by {step.operator.name} (needed by {step.needed_by or 'the goal'})" in text
        )
    assert f"chain problems: {len(knowledge.chain.problems) or 'none'}" in text
    assert "fallback when no layer is active: MB" in text


@pytest.mark.parametrize("state", TOY_STATES)
def test_explain_json_is_what_the_executor_decides(
    compiled: Path, knowledge: Knowledge, printed: io.StringIO, state: tuple[object, ...]
) -> None:
    assert explain(compiled, state=state_arg(state), json=True) == 0
    doc = json.loads(printed.getvalue())
    decision = Executor(knowledge.network).decide_state(state)  # type: ignore[arg-type]
    assert doc["action"] == decision.action
    assert doc["layer"] == decision.layer
    assert doc["subgoal"] == decision.subgoal
    assert tuple(doc["path"]) == decision.path
    assert tuple(doc["suppressed"]) == decision.suppressed
    assert doc["goal_reached"] == decision.goal_reached
    assert list(doc["state"].values()) == list(state)
    # Every verdict says something true about the state.
    index = {s.name: i for i, s in enumerate(knowledge.network.sensors)}
    for verdict, layer in zip(doc["layers"], knowledge.network.layers):
        holds = [lit.holds(state[index[lit.sensor]]) for lit in layer.condition.literals]  # type: ignore[arg-type]
        subgoal = layer.subgoal.holds(state[index[layer.subgoal.sensor]])  # type: ignore[arg-type]
        status = verdict["status"]
        if decision.goal_reached:
            assert status == "not scanned"
        elif status == "not matched":
            first = holds.index(False)
            assert verdict["reason"].startswith(f"{layer.condition.literals[first]} does not hold")
        elif status == "subgoal holds":
            assert all(holds) and subgoal
        else:
            assert all(holds) and not subgoal
            assert (status == "active") == (layer.name == decision.layer)
            assert (status == "suppressed") == (layer.name in decision.suppressed)


@pytest.mark.parametrize(
    ("state", "layer", "action", "path"),
    [
        # The two examples of docs/reference/semantics.md.
        ((0, 1, "+", "+"), "achieve bump=0", "MB", None),
        ((0, 0, "+", "+"), "achieve angle=0", "TL", "angle=+"),
    ],
)
def test_explain_prints_layer_subgoal_action_and_path(
    compiled: Path,
    knowledge: Knowledge,
    printed: io.StringIO,
    state: tuple[object, ...],
    layer: str,
    action: str,
    path: str | None,
) -> None:
    decision = Executor(knowledge.network).decide_state(state)  # type: ignore[arg-type]
    assert (decision.layer, decision.action) == (layer, action)
    assert explain(compiled, state=state_arg(state)) == 0
    text = printed.getvalue()
    index = next(x.index for x in knowledge.network.layers if x.name == layer)
    assert f"fires: layer {index}, {layer}\n" in text
    assert f"subgoal: {decision.subgoal}\n" in text
    assert f"action: {action}\n" in text
    assert f"path: {' -> '.join(decision.path)}\n" in text
    if path is not None:
        assert decision.path[0] == path
    assert f"suppressed: {', '.join(decision.suppressed) or 'none'}\n" in text


def test_explain_at_the_goal_says_so(compiled: Path, printed: io.StringIO) -> None:
    assert explain(compiled, state="prev=0,bump=0,angle=0,distance=0") == 0
    assert "the goal holds: no action" in printed.getvalue()


def test_readings_are_quantized_like_the_network_does(compiled: Path, printed: io.StringIO) -> None:
    explain(compiled, readings="prev=3, bump=0, angle=0.4, distance=2.5", json=True)
    by_readings = json.loads(printed.getvalue())
    printed.truncate(0)
    printed.seek(0)
    explain(compiled, state="prev=3,bump=0,angle=+,distance=+", json=True)
    assert by_readings == json.loads(printed.getvalue())


@pytest.mark.parametrize(
    ("flag", "text", "sensor", "hint"),
    [
        ("state", "bump=0,angle=+,distance=+", "prev", "give each of prev, bump, angle, distance once"),
        ("state", "prev=0,bump=0,angle=+,distance=+,speed=1", "speed", "the sensors are prev, bump"),
        ("state", "prev=0,bump=2,angle=+,distance=+", "bump", "its values are 0, 1"),
        ("state", "prev=0,bump=yes,angle=+,distance=+", "bump", "its values are 0, 1"),
        ("state", "prev=0,bump=0,angle=plus,distance=+", "angle", "its values are -, 0, +"),
        ("state", "prev=0,prev=1,bump=0,angle=+,distance=+", "prev", "given twice"),
        ("readings", "prev=0,bump=0,angle=left,distance=1", "angle", "is not a number"),
        ("readings", "prev=0,bump=0.5,angle=0,distance=1", "bump", "is not one of [0, 1]"),
        ("readings", "prev=0,bump=0,angle=nan,distance=1", "angle", "not nan"),
        ("readings", "prev=0,bump=0,angle=0", "distance", "give each of"),
    ],
)
def test_bad_inputs_name_the_sensor(compiled: Path, flag: str, text: str, sensor: str, hint: str) -> None:
    with pytest.raises(ReflexcError) as caught:
        explain(compiled, **{flag: text})
    assert f"'{sensor}'" in caught.value.message
    assert hint in caught.value.message
    assert caught.value.message.startswith(f"--{flag}: ")


@pytest.mark.parametrize("text", ["prev=0,,bump=0", "prev=0,bump", "prev=0,bump=", "=1"])
def test_malformed_items_are_errors(compiled: Path, text: str) -> None:
    with pytest.raises(ReflexcError, match="--state: "):
        explain(compiled, state=text)


def test_explain_needs_exactly_one_of_state_and_readings(compiled: Path) -> None:
    with pytest.raises(ReflexcError, match="exactly one of --state"):
        explain(compiled)
    parser = argparse.ArgumentParser()
    commands.add_commands(parser.add_subparsers())
    args = parser.parse_args(
        ["explain", str(compiled), "--state", "prev=0,bump=0,angle=0,distance=+", "--json"]
    )
    assert args.func is commands.cmd_explain and args.json
    with pytest.raises(SystemExit):
        parser.parse_args(["explain", str(compiled)])
    assert parser.parse_args(["inspect", str(compiled)]).func is commands.cmd_inspect


@pytest.mark.parametrize("command", ["inspect", "explain"])
def test_a_directory_without_knowledge_says_to_compile_first(tmp_path: Path, command: str) -> None:
    args = argparse.Namespace(dir=str(tmp_path), state="prev=0", readings=None, json=False)
    with pytest.raises(ReflexcError) as caught:
        getattr(commands, f"cmd_{command}")(args)
    assert str(tmp_path / "knowledge.json") in caught.value.message
    assert "run `reflexc compile SPEC -o" in caught.value.message and "first" in caught.value.message


def test_a_broken_knowledge_file_is_an_error_not_a_traceback(tmp_path: Path) -> None:
    (tmp_path / "knowledge.json").write_text("{not json", encoding="utf-8")
    with pytest.raises(ReflexcError, match="not a reflexc knowledge file"):
        commands.read_knowledge(tmp_path, need_chain=True)


def _eq(sensor: str, value: object) -> Literal:
    return Literal(sensor, EQ, (value,))  # type: ignore[arg-type]


def test_a_layer_whose_leaf_needs_no_action_steps_aside_and_the_fallback_is_reported() -> None:
    sensors = (SensorIR("a", (0, 1)), SensorIR("b", (0, 1)))
    idle = Tree("a=1", Leaf("1", None, samples=4))
    network = Network(
        sensors,
        ("go", "stop"),
        Pattern((_eq("a", 1), _eq("b", 1))),
        (
            Layer(0, "achieve a=1", Pattern(), _eq("a", 1), "a=1", tree=idle),
            Layer(1, "achieve b=1", Pattern((_eq("a", 0),)), _eq("b", 1), "b=1", action="go"),
            Layer(2, "achieve a=1 by stopping", Pattern((_eq("b", 0),)), _eq("a", 1), "a=1", action="stop"),
        ),
        fallback="stop",
    )
    e = explaining.explain_state(network, (0, 0))
    assert [v.status for v in e.verdicts] == ["stepped aside", "active", "suppressed"]
    assert e.decision.action == "go" and e.verdicts[1].reason == "go by its fixed action"
    assert e.verdicts[2].reason == "matched, but achieve b=1 comes first"
    e = explaining.explain_state(network, (0, 1))
    assert [v.status for v in e.verdicts] == ["stepped aside", "subgoal holds", "not matched"]
    assert e.fallback_used and e.decision.action == "stop"
    e = explaining.explain_state(network, (1, 0))
    assert e.verdicts[1].reason == "a=0 does not hold (a=1)"
    assert explaining.explanation_dict(e)["fallback_used"]
