"""reflexc verify: the network run over the states the data visited, through the seen outcomes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from reflexc.ir import EQ, Layer, Literal, Network, Pattern, Record
from reflexc.learn.model import likely
from reflexc.pipeline import compile_records
from reflexc.plan.verify import verify
from reflexc.spec.model import BOOL, DISCRETE, LOW, Action, Parameters, Sensor, Spec
from tests.toy import toy_records, toy_spec

ROOT = Path(__file__).resolve().parent.parent


def test_the_toy_network_reaches_the_goal_from_every_state_the_data_visited() -> None:
    spec = toy_spec()
    records = toy_records(800, 1)
    knowledge = compile_records(spec, records)
    checked = verify(knowledge.network, records)
    assert checked.states > 10
    assert checked.reach == checked.states and checked.share == 1.0
    assert not checked.traps and not checked.dead_ends and not checked.never_active


def _turner(spec_network: Network, action: str) -> Network:
    """The toy network with one layer that only ever turns (it never drives)."""
    layer = Layer(0, "achieve distance=0", Pattern(()), Literal("distance", EQ, ("0",)), "op", action=action)
    return Network(spec_network.sensors, spec_network.actions, spec_network.goal, (layer,), None, {})


def test_a_network_that_circles_is_a_trap_with_its_layer_and_action() -> None:
    spec = toy_spec()
    records = toy_records(800, 1)
    network = _turner(compile_records(spec, records).network, "TL")
    checked = verify(network, records)
    assert checked.reach == 0 and checked.traps
    trap = checked.traps[0]
    assert trap.layers == ("achieve distance=0",) and trap.actions == ("TL",)
    assert "cycle" in checked.summary() and checked.problems


def test_an_action_never_tried_in_a_state_counts_as_untried_not_as_reached() -> None:
    spec = toy_spec()
    state = (0, 0, "+", "+")
    records = [Record(state, "MF", (3, 1, "+", "+")), Record((3, 1, "+", "+"), "MB", (4, 0, "+", "+"))]
    network = _turner(compile_records(spec, toy_records(800, 1)).network, "TR")
    checked = verify(network, records)
    assert checked.untried == checked.states == 3 and checked.reach == 0


def test_verify_and_strict_compile_on_the_command_line(tmp_path: Path) -> None:
    def reflexc(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, "-m", "reflexc.cli", *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            timeout=300,
        )

    spec = str(ROOT / "examples" / "corridor" / "corridor.rfx")
    out = tmp_path / "corridor"
    assert reflexc("learn", spec, "--transitions", "600", "-o", str(out)).returncode == 0
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "## Verification" in report and "the network reaches the goal" in report
    done = reflexc("verify", spec, str(out))
    assert done.returncode == 0 and "verify: from" in done.stderr


def test_over_the_whole_state_space_the_model_sees_the_toy_network_reach_the_goal() -> None:
    spec = toy_spec()
    records = toy_records(2000, 1)
    model = verify(compile_records(spec, records).network, records, spec).model
    assert model is not None
    assert model.states == 5 * 2 * 3 * 1  # every prev, bump and angle with the distance not yet 0
    assert model.reach == model.states and model.entered_reach == model.entered > 0
    assert not model.traps


def test_under_the_model_a_network_that_only_turns_circles_everywhere() -> None:
    spec = toy_spec()
    records = toy_records(2000, 1)
    checked = verify(_turner(compile_records(spec, records).network, "TL"), records, spec)
    assert checked.model is not None and checked.model.reach == 0 and checked.model.traps
    assert checked.model.traps[0].actions == ("TL",) and checked.problems
    assert "under the learned outcome model" in checked.model.summary()


# ---- The model check's chances: outcomes rarer than MIN_EDGE are left out of both sides ----


def _line_spec(length: int) -> Spec:
    """A robot on a line of `length` + 1 cells that drives forward to the last, with a lamp
    that a movement now and then switches (it matters to nothing)."""
    return Spec(
        name="line",
        description="drive to the end of a line",
        sensors=(
            Sensor("pos", DISCRETE, tuple(range(length + 1)), index=0, goal=True),
            Sensor("lamp", BOOL, (0, 1), index=1),
        ),
        actions=(Action("MF", LOW), Action("MB", LOW)),
        events=(),
        goal=Pattern((Literal("pos", EQ, (length,)),)),
        parameters=Parameters({}),
    )


def _driver(spec: Spec, length: int) -> Network:
    layer = Layer(0, f"achieve pos={length}", Pattern(()), Literal("pos", EQ, (length,)), "op", action="MF")
    return Network(spec.sensors_ir(), spec.action_names, spec.goal, (layer,), None, {})


def test_kept_outcomes_share_the_whole_chance_and_rare_ones_are_left_out() -> None:
    before = (9,)
    a, b, c, d = ((i,) for i in range(4))
    kept = likely(before, [(a, 0.6), (b, 0.3), (c, 0.06), (d, 0.04)])
    assert [s for s, _ in kept] == [a, b] and [p for _, p in kept] == pytest.approx([2 / 3, 1 / 3])
    spread = likely(before, [((i,), 0.05) for i in range(20)])  # nothing likely: all of it is kept
    assert len(spread) == 20 and [p for _, p in spread] == pytest.approx([0.05] * 20)


def test_a_likely_change_spread_over_another_sensors_values_is_kept() -> None:
    # (distance, bearing): a step brings the distance from 2 to 1 in 34% of the prediction, the
    # bearing turning with it (each such outcome under MIN_EDGE). Cut by joint chance, only the
    # outcomes where the distance stays were left. Left out: the distance changing alone (9%),
    # to 3 (2%), and the bearing to 3 (9%).
    outcomes = [
        ((2, 0), 0.41),
        ((2, 2), 0.20),
        ((2, 1), 0.03),
        ((1, 1), 0.09),
        ((1, 2), 0.09),
        ((1, 0), 0.09),
        ((1, 3), 0.07),
        ((3, 3), 0.02),
    ]
    kept = dict(likely((2, 0), outcomes))
    assert set(kept) == {(2, 0), (2, 2), (2, 1), (1, 1), (1, 2)}
    assert kept[(1, 1)] == pytest.approx(0.09 / 0.82) and sum(kept.values()) == pytest.approx(1.0)


def test_a_task_many_movements_deep_reaches_the_goal_though_every_movement_leaks_a_little() -> None:
    # Every drive moves one cell on; one in 14 also switches the lamp (7%, under MIN_EDGE), and
    # a movement from a lamp-on state never was seen. Counting that 7% as failure at each of
    # 30 cells left the start 0.93^30 = 11% of reaching the goal ("a cycle with no way out").
    length = 30
    spec = _line_spec(length)
    records = []
    for pos in range(length):
        for k in range(14):
            lamp = 1 if k == 0 else 0
            records.append(Record((pos, 0), "MF", (pos + 1, lamp)))
    model = verify(_driver(spec, length), records, spec).model
    assert model is not None
    start = (0, 0)
    assert start not in model.unreached
    assert model.reach == model.states and not model.traps


def test_a_cycle_that_leaks_a_few_percent_a_turn_is_still_a_cycle_with_no_way_out() -> None:
    # From 0 a drive reaches 1 and from 1 it falls back to 0 (the line wraps), and one in 25
    # gets to the end instead: the model's 4% to the goal is left out, so the pair is a trap.
    length = 2
    spec = _line_spec(length)
    records = [Record((0, 0), "MF", (1, 0)) for _ in range(25)]
    records += [Record((1, 0), "MF", (0, 0)) for _ in range(24)] + [Record((1, 0), "MF", (2, 0))]
    model = verify(_driver(spec, length), records, spec).model
    assert model is not None
    assert {(0, 0), (1, 0)} <= model.unreached
    assert [trap.states for trap in model.traps] == [2]
    assert set(model.traps[0].members) == {(0, 0), (1, 0)}
    # 25 + 25 drives were logged from its two states: the cycle rests on the data
    assert model.traps[0].tries == 50
    assert "never made" not in model.summary()
    assert "the data made its actions in its states 50 times" in model.traps[0].text()


def test_a_cycle_the_data_never_made_says_so() -> None:
    # Drives were logged from 0 only; the model gives 1 the outcomes of 0's drives (it has no
    # row of its own for 1), so 1 -> 1 is a cycle of the model's making.
    length = 2
    spec = _line_spec(length)
    records = [Record((0, 0), "MF", (1, 0)) for _ in range(20)] + [Record((0, 0), "MF", (0, 0))]
    model = verify(_driver(spec, length), records, spec).model
    assert model is not None
    assert [(trap.members, trap.tries) for trap in model.traps] == [(((1, 0),), 0)]
    assert "the data never made its actions in its states" in model.traps[0].text()
    assert "1 cycle with no way out (the data never made it)" in model.summary()


def test_a_history_sensor_keeps_its_value_through_an_action_that_does_not_set_it() -> None:
    # `last` records whether the last movement was a drive; BEEP (it only lights the lamp)
    # leaves it as it was. The network beeps once, then drives twice; with `last` 0 it only
    # beeps (a real trap). The data beeped mostly with `last` 0: taking BEEP's most common
    # value after for every state put the robot that had driven into the trap after its beep.
    spec = Spec(
        name="beeper",
        description="beep, then drive to the end",
        sensors=(
            Sensor("last", DISCRETE, (0, 1), index=0, history=True),
            Sensor("lamp", BOOL, (0, 1), index=1),
            Sensor("pos", DISCRETE, (0, 1, 2), index=2, goal=True),
        ),
        actions=(Action("MF", LOW), Action("BEEP", LOW)),
        events=(),
        goal=Pattern((Literal("pos", EQ, (2,)),)),
        parameters=Parameters({}),
    )
    done = Literal("pos", EQ, (2,))
    last = Literal("last", EQ, (1,))
    lamp = [Literal("lamp", EQ, (v,)) for v in (0, 1)]
    layers = (
        Layer(0, "beep", Pattern((last, lamp[0])), done, "op", action="BEEP"),
        Layer(1, "drive", Pattern((last, lamp[1])), done, "op", action="MF"),
        Layer(2, "wait", Pattern(()), done, "op", action="BEEP"),
    )
    network = Network(spec.sensors_ir(), spec.action_names, spec.goal, layers, None, {})
    records = [Record((0, 0, 0), "BEEP", (0, 1, 0)) for _ in range(10)]
    records += [Record((0, 1, 0), "BEEP", (0, 1, 0)) for _ in range(10)]
    records += [Record((1, 0, 0), "BEEP", (1, 1, 0)) for _ in range(3)]
    records += [Record((1, 1, p), "MF", (1, 1, p + 1)) for p in (0, 1) for _ in range(10)]
    model = verify(network, records, spec).model
    assert model is not None
    assert (1, 0, 0) not in model.unreached  # beep, drive, drive
    assert (0, 0, 0) in model.unreached and (0, 1, 0) in model.unreached  # beeping forever
    assert all(trap.example[0] == ("last", 0) for trap in model.traps) and model.traps


def _wrapping_line(escape_to: int) -> tuple[Spec, list[Record]]:
    """The line of length 2 whose drives go round 0 -> 1 -> 0 (a trap), with MB seen to take
    the robot from either cell to `escape_to`."""
    spec = _line_spec(2)
    records = [Record((0, 0), "MF", (1, 0)) for _ in range(20)]
    records += [Record((1, 0), "MF", (0, 0)) for _ in range(20)]
    records += [Record((p, 0), "MB", (escape_to, 0)) for p in (0, 1) for _ in range(20)]
    return spec, records


def test_a_cycle_the_cycle_escape_gets_out_of_says_so() -> None:
    spec, records = _wrapping_line(2)
    network = _driver(spec, 2)
    network = Network(
        network.sensors,
        network.actions,
        network.goal,
        network.layers,
        None,
        {"cycle_escape": "MB", "cycle_escape_moves": 1},
    )
    model = verify(network, records, spec).model
    assert model is not None and len(model.traps) == 1  # the network still circles
    assert model.traps[0].escape == "MB 1 time"
    assert "the cycle escape (MB 1 time) gets out of it under the model" in model.traps[0].text()
    assert "1 cycle with no way out, left by the cycle escape under the model" in model.summary()
    # An escape that leads back into the cycle gets the robot nowhere.
    spec, records = _wrapping_line(0)
    model = verify(network, records, spec).model
    assert model is not None and len(model.traps) == 1 and model.traps[0].escape == ""
    assert "escape" not in model.summary()
