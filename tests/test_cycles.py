"""Limit cycles: the in-memory CycleGuard and the emitted Controller.act break them alike."""

from __future__ import annotations

import dataclasses
import random
import types

from reflexc.emit import emit_python
from reflexc.ir import Tally
from reflexc.learn.escape import ESCAPE_PATTERN, EscapeLater, escape_rows, learn_escape, progress_sensors
from reflexc.learn.trees import Row
from reflexc.pipeline import compile_records
from reflexc.plan.executor import CycleGuard, Executor
from reflexc.runtime.cycles import _CycleGuard
from tests.toy import toy_records, toy_spec


def network(escape: str = "TL"):  # type: ignore[no-untyped-def]
    net = compile_records(toy_spec(), toy_records(3000, seed=1)).network
    meta = dict(net.metadata, cycle_escape=escape, cycle_escape_moves=2, cycle_repeats=3)
    return dataclasses.replace(net, metadata=meta)


def module(net):  # type: ignore[no-untyped-def]
    mod = types.ModuleType("controller_under_test")
    exec(compile(emit_python(net), "controller.py", "exec"), mod.__dict__)
    return mod


def readings(bump: int, angle: float) -> dict[str, float]:
    return {"prev": 0, "bump": bump, "angle": angle, "distance": 2.0}


def test_a_repeating_pair_of_states_is_broken_by_the_escape_action() -> None:
    net = network()
    guard = CycleGuard(Executor(net))
    loop = [readings(1, 0.5), readings(0, 0.5)]  # back off, turn, bump again, ...
    issued = [guard(loop[i % 2]) for i in range(10)]
    plain = [Executor(net).decide(loop[i % 2]) for i in range(10)]
    assert issued[:6] == plain[:6]  # three repeats of the period-2 cycle
    assert issued[6:8] == ["TL", "TL"] and guard.cycles == 1


def test_emitted_act_matches_the_guard_on_random_walks_with_cycles() -> None:
    net = network()
    mod = module(net)
    rng = random.Random(3)
    pool = [readings(b, a) for b in (0, 1) for a in (-0.5, 0.0, 0.5)]
    for _ in range(200):
        guard, controller = CycleGuard(Executor(net)), mod.Controller()
        # Short runs over few states make cycles frequent.
        period = [rng.choice(pool) for _ in range(rng.randint(1, 4))]
        walk = [rng.choice(pool) if rng.random() < 0.2 else period[i % len(period)] for i in range(40)]
        assert [guard(r) for r in walk] == [controller.act(r) for r in walk]
        assert guard.cycles == controller.cycles


def test_no_escape_action_means_act_is_step() -> None:
    net = dataclasses.replace(network(escape=""), escape=None)  # none named, none learned
    mod = module(net)
    controller = mod.Controller()
    loop = [readings(1, 0.5), readings(0, 0.5)] * 8
    assert [controller.act(r) for r in loop] == [mod.decide(r) for r in loop]
    assert controller.cycles == 0


def test_a_spec_that_names_no_escape_gets_the_escape_tree_learned_from_the_data() -> None:
    net = network(escape="")
    assert net.escape is not None and net.escape.pattern == ESCAPE_PATTERN
    mod = module(net)
    assert mod.CYCLE_ESCAPE is mod._escape
    loop = [readings(1, 0.5), readings(0, 0.5)]
    guard, controller = CycleGuard(Executor(net)), mod.Controller()
    issued = [guard(loop[i % 2]) for i in range(10)]
    assert [controller.act(loop[i % 2]) for i in range(10)] == issued
    # The cycle is noticed in the state of loop[1]; the tree is asked there, once, and its
    # action issued cycle_escape_moves times, whatever the states on the way.
    noticed = Executor(net).quantize(loop[1])
    expected = mod._escape(noticed)
    assert expected in net.actions
    assert issued[6:8] == [expected, expected] and guard.cycles == controller.cycles == 1


def test_with_no_named_escape_the_executor_and_the_emitted_module_take_the_same_turn() -> None:
    net = network(escape="")
    mod = module(net)
    loop = [readings(1, 0.5), readings(0, 0.5)]  # the escape never gets the robot out
    guard, controller = CycleGuard(Executor(net)), mod.Controller()
    issued = [guard(loop[i % 2]) for i in range(60)]
    assert [controller.act(loop[i % 2]) for i in range(60)] == issued
    noticed = Executor(net).quantize(loop[1])
    assert guard.cycles == controller.cycles == 10  # noticed after decisions 6, 12, ..., 60
    escapes = [issued[i] for i in range(6, 60, 6)]
    # the tree's answer in the state noticed, then every other action in turn, then again
    assert escapes[0] == mod._escape(noticed)
    turn = len(net.actions)
    assert sorted(escapes[:turn]) == sorted(net.actions) and escapes[turn] == escapes[0]


def test_the_escape_grown_later_is_the_escape_of_the_records_it_was_taken_from() -> None:
    """reflexc learn compiles its rounds without the escape tree and grows it when a cycle
    asks (EscapeLater): from the rows as they were at the compile, whatever was added since."""
    spec = toy_spec()
    records = toy_records(3000, seed=2)
    tally = Tally(growing=True)
    for record in records[:1000]:
        tally.add(record)
    later = EscapeLater(spec, tally)
    for record in records[1000:]:
        tally.add(record)  # the round goes on moving
    assert later.exists
    assert later.tree() == learn_escape(spec, records[:1000]) != learn_escape(spec, records)
    assert later.tree() is later.tree()  # grown once
    # The guard asks for it only when a cycle needs it, and walks what learn_escape would give.
    net = dataclasses.replace(network(escape=""), escape=None)
    whole = dataclasses.replace(net, escape=learn_escape(spec, toy_records(3000, seed=1)))
    asked = EscapeLater(spec, toy_records(3000, seed=1))
    loop = [readings(1, 0.5), readings(0, 0.5)]
    lazy, eager = CycleGuard(Executor(net), asked), CycleGuard(Executor(whole))
    assert asked._tree is None  # not grown before a cycle asks
    assert [lazy(loop[i % 2]) for i in range(10)] == [eager(loop[i % 2]) for i in range(10)]
    assert asked._tree is not None and lazy.cycles == eager.cycles == 1


def test_the_emitted_escape_tree_walks_as_the_executor_does_in_every_state() -> None:
    net = network(escape="")
    mod = module(net)
    guard = CycleGuard(Executor(net))
    for bump in (0, 1):
        for angle in (-0.5, 0.0, 0.5):
            for distance in (0.1, 2.0):
                state = Executor(net).quantize(
                    {"prev": 0, "bump": bump, "angle": angle, "distance": distance}
                )
                assert callable(guard.escape)
                assert guard.escape(state) == mod._escape(state)


def test_an_escape_never_counts_a_movement_that_changed_a_goal_sensor() -> None:
    spec = toy_spec()
    records = toy_records(3000, seed=1)
    distance = spec.sensor_names.index("distance")
    assert progress_sensors(spec) == (distance,)
    rows = dict(escape_rows(spec, records))
    assert sum(rows.values()) == len(records)
    for r in records:
        changed = any(
            a != b for i, (a, b) in enumerate(zip(r.before, r.after)) if not spec.sensors[i].history
        )
        escaped = changed and r.before[distance] == r.after[distance]
        assert Row(r.before, r.action, escaped) in rows
    assert any(row.success for row in rows) and not all(row.success for row in rows)


def _periodic(history: list[tuple[object, str]], repeats: int) -> int:
    """The shortest period the history ends in, repeated `repeats` times (0: none), by brute force."""
    for period in range(1, len(history) // repeats + 1):
        n = period * repeats
        if all(history[-n + i] == history[-n + i % period] for i in range(n)):
            return period
    return 0


def test_a_cycle_of_period_eight_is_broken_as_soon_as_it_has_repeated() -> None:
    guard = _CycleGuard(64, 3, "ESC", 2)
    cycle = [((k,), "A" if k % 2 else "B") for k in range(8)]
    issued = [guard.issue(*cycle[i % 8]) for i in range(26)]
    assert guard.cycles == 1
    assert issued[:24] == [cycle[i % 8][1] for i in range(24)]  # 3 repeats of 8 decisions
    assert issued[24:26] == ["ESC", "ESC"]


def test_a_cycle_noticed_again_at_once_gets_an_escape_not_issued_yet() -> None:
    guard = _CycleGuard(64, 3, "ESC", 1, again=lambda state: "AGAIN", others=("A", "ESC", "B", "C"))
    caught = [((1,), "A"), ((2,), "B")]  # the escape does not get the robot out: the same cycle
    issued = [guard.issue(*caught[i % 2]) for i in range(37)]
    assert guard.cycles == 6  # noticed after decisions 6, 12, 18, 24, 30 and 36
    escapes = [issued[i] for i in (6, 12, 18, 24, 30, 36)]
    # the named escape, the learned one, then the actions not issued yet in turn; all issued,
    # the turn starts again
    assert escapes == ["ESC", "AGAIN", "A", "B", "C", "ESC"]
    assert all(issued[i] == caught[i % 2][1] for i in range(37) if i not in (6, 12, 18, 24, 30, 36))


def test_with_no_named_escape_a_cycle_noticed_again_gets_an_escape_not_issued_yet_in_its_state() -> None:
    # The tree's answer is the data's escape in the state noticed. Where it did not get the
    # robot out, the next cycle noticed in that state gets an action not issued there yet (the
    # door-key grid shutting the door it has just opened to open it again, its escape a turn the
    # network turns back from); all issued, the turn starts again with the tree's answer.
    guard = _CycleGuard(64, 3, lambda state: "T", 1, others=("A", "T", "B"))
    caught = [((1,), "A"), ((2,), "B")]
    issued = [guard.issue(*caught[i % 2]) for i in range(25)]
    assert guard.cycles == 4  # all noticed in state (2,), after decisions 6, 12, 18 and 24
    assert [issued[i] for i in (6, 12, 18, 24)] == ["T", "A", "B", "T"]


def test_with_no_named_escape_each_state_noticed_gets_the_trees_answer_there_first() -> None:
    answers = {(1,): "T", (2,): "U"}
    guard = _CycleGuard(64, 3, answers.get, 1, others=("A", "T", "U", "B"))
    caught = [((1,), "A"), ((2,), "B")]
    # noticed in (2,) after decision 6; then, after one step out of phase, twice in (1,)
    issued = [guard.issue(*caught[i % 2]) for i in range(6)]
    issued += [guard.issue(*caught[(i + 1) % 2]) for i in range(13)]
    assert guard.cycles == 3
    assert [issued[i] for i in (6, 12, 18)] == ["U", "T", "A"]


def test_a_cycle_that_shares_no_pair_with_the_last_one_gets_the_named_escape() -> None:
    guard = _CycleGuard(64, 3, "ESC", 1, again=lambda state: "AGAIN")
    first = [((1,), "A"), ((2,), "B")]
    other = [((3,), "A"), ((4,), "B")]
    issued = [guard.issue(*first[i % 2]) for i in range(7)]
    issued += [guard.issue(*other[i % 2]) for i in range(7)]
    assert guard.cycles == 2 and issued[6] == issued[13] == "ESC"


def test_a_named_escape_is_followed_by_the_learned_one_when_the_robot_stays_caught() -> None:
    loop = [readings(1, 0.5), readings(0, 0.5)]
    learned = network(escape="")
    noticed = Executor(learned).quantize(loop[1])  # where the cycle of the loop is noticed
    tree_says = module(learned)._escape(noticed)
    named = next(a for a in learned.actions if a != tree_says)
    net = network(escape=named)  # the spec's escape, and the escape tree learned beside it
    mod = module(net)
    assert mod.CYCLE_ESCAPE == named and mod.CYCLE_ESCAPE_AGAIN is mod._escape
    guard, controller = CycleGuard(Executor(net)), mod.Controller()
    issued = [guard(loop[i % 2]) for i in range(20)]
    assert [controller.act(loop[i % 2]) for i in range(20)] == issued
    assert guard.cycles == controller.cycles == 3  # noticed after decisions 6, 12 and 18
    # The loop goes on as it was (the readings do not follow the escape): each cycle is the
    # last one again, so the named escape is followed by the tree's answer in the state noticed,
    # then by the first action neither issued.
    third = next(a for a in net.actions if a not in (named, tree_says))
    assert issued[6:8] == [named] * 2 and issued[12:14] == [tree_says] * 2 and issued[18:20] == [third] * 2


def test_the_guard_finds_the_shortest_cycle_a_brute_force_search_finds() -> None:
    rng = random.Random(5)
    for _ in range(300):
        guard = _CycleGuard(64, 3, "ESC", 1)
        period = [((rng.randint(0, 3),), rng.choice("AB")) for _ in range(rng.randint(1, 12))]
        history: list[tuple[object, str]] = []
        for i in range(80):
            pair = rng.choice(period) if rng.random() < 0.1 else period[i % len(period)]
            history.append(pair)
            before = guard.cycles
            guard.issue(*pair)
            expected = _periodic(history[-192:], 3) != 0
            assert (guard.cycles > before) == expected, (history, guard.cycles)
            if expected:
                history = []


def test_the_learned_escape_is_drawn_beside_the_layer_trees_and_nothing_without_one(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from reflexc.pipeline import write_diagrams

    knowledge = compile_records(toy_spec(), toy_records(3000, seed=1))
    assert knowledge.network.escape is not None  # the toy spec names no cycle_escape
    learned = write_diagrams(knowledge, tmp_path / "learned", warn=lambda text: None, dot="no-such-dot")
    assert tmp_path / "learned" / "trees" / "cycle_escape.dot" in learned
    text = (tmp_path / "learned" / "trees" / "cycle_escape.dot").read_text()
    assert "limit-cycle escape" in text
    named = dataclasses.replace(knowledge, network=dataclasses.replace(knowledge.network, escape=None))
    drawn = write_diagrams(named, tmp_path / "named", warn=lambda text: None, dot="no-such-dot")
    assert not any(p.name.startswith("cycle_escape") for p in drawn)


def test_report_md_says_which_escape_the_controller_uses() -> None:
    from reflexc.emit.report import report_markdown

    knowledge = compile_records(toy_spec(), toy_records(3000, seed=1))
    learned = report_markdown(knowledge)
    assert "## Limit-cycle escape (Controller.act)" in learned
    assert "learned from the data (the spec names none)" in learned
    network = dataclasses.replace(
        knowledge.network, escape=None, metadata=dict(knowledge.network.metadata, cycle_escape="TL")
    )
    named = report_markdown(dataclasses.replace(knowledge, network=network))
    assert "the spec's `cycle_escape`: `TL`" in named and "learned from the data" not in named
    both = dataclasses.replace(network, escape=knowledge.network.escape)
    again = report_markdown(dataclasses.replace(knowledge, network=both))
    assert "the spec's `cycle_escape`: `TL`" in again and "noticed again at once" in again


def test_the_trace_shows_each_escape_move_act_issues() -> None:
    net = network()
    mod = module(net)
    records: list[dict] = []  # type: ignore[type-arg]
    controller = mod.Controller(trace=records.append)
    loop = [readings(1, 0.5), readings(0, 0.5)]  # back off, turn, bump again, ...
    issued = [controller.act(loop[i % 2]) for i in range(10)]
    assert len(records) == 10  # one record a step, under act() as under step()
    assert [r["issued"] for r in records] == issued
    assert [r["action"] for r in records[6:8]] != ["TL", "TL"] and issued[6:8] == ["TL", "TL"]
    plain = mod.Controller(trace=records.append)
    assert plain.step(loop[0]) == records[-1]["issued"] == records[-1]["action"]
