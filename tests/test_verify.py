"""reflexc verify: the network run over the states the data visited, through the seen outcomes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from reflexc.ir import EQ, Layer, Literal, Network, Pattern, Record
from reflexc.pipeline import compile_records
from reflexc.plan.verify import verify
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
