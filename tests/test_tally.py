"""The tally and its folds: what the learning loop counts as it moves is what counting every
record again gives, stage by stage and compile by compile."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pytest

from reflexc.emit.python import emit_python
from reflexc.ir import Move, Record, Tally
from reflexc.learn.escape import escape_rows
from reflexc.logs.jsonl import Quantizer
from reflexc.pipeline import compile_raw, compile_records
from reflexc.plan.backward import clobber_rate, restores_itself, shown_needed
from reflexc.plan.network import _layer_rows, outcome_table
from reflexc.plan.store import knowledge_to_json
from reflexc.robots.collect import collect
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from tests.toy import toy_records, toy_spec

SPECS = Path(__file__).resolve().parent.parent / "specs"


def _per_action(counts: dict[str, int], move: Move, n: int) -> None:
    counts[move[1]] = counts.get(move[1], 0) + n


def test_a_tally_counts_each_distinct_movement_in_the_order_it_first_occurs():
    records = toy_records(300, 1)
    tally = Tally(records)
    expected = Counter((r.before, r.action, r.after) for r in records)
    assert list(tally.moves.items()) == list(expected.items())
    assert tally.records == len(records)


def test_a_growing_tally_folds_in_only_the_records_added_since():
    records = toy_records(400, 2)
    spec = toy_spec()
    tally = Tally(records[:250], growing=True)
    calls = []

    def step(counts: dict[str, int], move: Move, n: int) -> None:
        calls.append(n)
        _per_action(counts, move, n)

    first = dict(tally.fold(spec, "per action", dict, step))
    assert len(calls) == len(tally.moves)  # from scratch: each distinct movement once
    for r in records[250:]:
        tally.add(r)
    calls.clear()
    again = tally.fold(spec, "per action", dict, step)
    assert calls == [1] * 150  # caught up record by record
    assert again == Tally(records).fold(spec, "per action", dict, _per_action)
    assert list(again) == list(Tally(records).fold(spec, "per action", dict, _per_action))
    assert first != again
    calls.clear()
    assert tally.fold(spec, "per action", dict, step) is again and not calls  # nothing new


def test_a_fold_is_kept_for_its_owner_and_key_alone():
    tally = Tally(toy_records(100, 3))
    one, other = toy_spec(), toy_spec()
    a = tally.fold(one, "per action", dict, _per_action)
    assert tally.fold(other, "per action", dict, _per_action) is not a
    assert tally.fold(one, "another key", dict, _per_action) is not a


def test_a_tally_that_does_not_grow_folds_again_after_an_add():
    records = toy_records(200, 4)
    tally = Tally(records[:100])
    spec = toy_spec()
    tally.fold(spec, "per action", dict, _per_action)
    for r in records[100:]:
        tally.add(r)
    assert tally.fold(spec, "per action", dict, _per_action) == Tally(records).fold(
        spec, "per action", dict, _per_action
    )


def _rover_records(n: int, seed: int, name: str = "rover") -> tuple[object, list[Record]]:
    spec = load_spec(SPECS / f"{name}.rfx")
    quantize = Quantizer(spec.sensors_ir()).transition
    return spec, [quantize(t) for t in collect(spec, n, seed)]


def test_each_stage_on_a_growing_tally_gives_what_the_records_so_far_give():
    spec, records = _rover_records(900, 5)
    knowledge = compile_records(spec, records)  # type: ignore[arg-type]
    steps = knowledge.chain.steps
    assert len(steps) >= 3
    tally = Tally(growing=True)
    for i, r in enumerate(records, start=1):
        tally.add(r)
        if i % 150:
            continue
        so_far = records[:i]
        assert outcome_table(spec, tally) == outcome_table(spec, so_far)  # type: ignore[arg-type]
        assert escape_rows(spec, tally) == escape_rows(spec, so_far)  # type: ignore[arg-type]
        for step in steps:
            assert _layer_rows(spec, tally, step) == _layer_rows(spec, so_far, step)  # type: ignore[arg-type]
            op = step.operator
            for other in steps:
                assert clobber_rate(spec, tally, step, other.literal) == clobber_rate(  # type: ignore[arg-type]
                    spec,  # type: ignore[arg-type]
                    so_far,
                    step,
                    other.literal,
                )
                lit = other.literal
                if lit.sensor == op.effect.sensor:
                    continue
                assert restores_itself(spec, tally, op, lit) == restores_itself(spec, so_far, op, lit)  # type: ignore[arg-type]
                assert shown_needed(spec, tally, op, lit) == shown_needed(spec, so_far, op, lit)  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["rover", "gripper"])
def test_compiling_a_growing_tally_round_by_round_gives_the_bytes_of_compiling_all_records(name: str):
    spec, records = _rover_records(1000, 6, name)
    tally, basis = Tally(growing=True), Tally()
    for i, r in enumerate(records, start=1):
        tally.add(r)
        if i <= 300:
            basis.add(r)
        if i % 100:
            continue
        kept = compile_records(spec, tally, basis)  # type: ignore[arg-type]
        again = compile_records(spec, records[:i], records[: min(i, 300)])  # type: ignore[arg-type]
        assert knowledge_to_json(kept) == knowledge_to_json(again)
        assert emit_python(kept.network) == emit_python(again.network)


def test_every_round_of_learn_is_the_knowledge_of_compiling_its_data_from_scratch():
    spec = load_spec(SPECS / "rover.rfx")
    seen = []
    raw, _, rounds = learn(
        spec,
        900,
        1,
        random_first=400,
        round_size=100,
        strategy="directed",
        on_knowledge=lambda spent, k: seen.append(k),
    )
    assert not any("restart" in r.event for r in rounds)  # the data kept are raw[:n] throughout
    assert len(seen) >= 5
    for knowledge in seen:
        n = knowledge.transitions
        again = compile_raw(spec, raw[:n], raw[:400])
        assert knowledge_to_json(knowledge) == knowledge_to_json(again)
        assert emit_python(knowledge.network) == emit_python(again.network)
