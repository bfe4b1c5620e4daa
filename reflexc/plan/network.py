"""Step 4b: the subgoal chain and per-layer decision trees as a reflexion network (reflexc.pipeline runs it)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass

from reflexc import __version__
from reflexc.ir import Layer, Leaf, Move, Network, Operator, Record, Records, Tree, Value, tally_of
from reflexc.learn.escape import learn_escape
from reflexc.learn.generalize import Generalization, event_explains
from reflexc.learn.trees import Row, TreeMemo, learn_counted_tree
from reflexc.plan.backward import Chain, ChainStep
from reflexc.plan.policy import Policy
from reflexc.spec.model import LOW, Spec


@dataclass(frozen=True)
class Knowledge:
    """Everything compiling learned: operators, the chain, the network, and the evidence."""

    spec_name: str
    spec_sha256: str
    transitions: int
    generalization: Generalization
    chain: Chain
    network: Network
    tree_notes: tuple[tuple[str, str], ...]  # (layer name, note)
    policy: Policy | None = None  # planner "policy": what it planned (the layers are its)

    @property
    def complete(self) -> bool:
        """Whether the network can reach the goal: the chain is complete, or (planner
        "policy") the policy reaches it from a state the data visited."""
        if self.policy is not None:
            return self.policy.visited_solved > 0
        return self.chain.complete


def _layer_rows(spec: Spec, records: Records, step: ChainStep) -> list[tuple[Row, int]]:
    """The tries of low-level actions from the states where the chain pursues this subgoal: each
    distinct one with how many times it was made, in the order each first occurs."""
    names = spec.sensor_names
    k = names.index(step.literal.sensor)
    low = {a.name for a in spec.actions if a.level == LOW}

    # A try's row follows from its states and action alone: each distinct movement is judged once.
    moving = [i for i, s in enumerate(spec.sensors) if not s.history]

    def count(rows: dict[Row, int], move: Move, n: int) -> None:
        before, action, after = move
        if action not in low or step.literal.holds(before[k]) or not step.condition.holds(names, before):
            return
        success = step.literal.holds(after[k]) and event_explains(spec, Record(before, action, after)) is None
        row = Row(before, action, success, all(before[i] == after[i] for i in moving))
        rows[row] = rows.get(row, 0) + n

    rows: dict[Row, int] = tally_of(records).fold(
        spec, ("layer rows", step.literal, step.condition), dict, count
    )
    return list(rows.items())


def _tree_for(spec: Spec, records: Records, step: ChainStep) -> tuple[Tree, str]:
    """The layer's tree, learned in the states where the chain pursues this subgoal (its
    condition holds). With too few successes there, the layer issues the movement its
    operator was learned from (its conditions are what the chain relies on); a tree learned
    over all states instead answered with whatever made the change elsewhere (backing onto
    a target behind, when the layer had just faced the target ahead)."""
    min_samples = spec.settings.tree_min_samples
    features = [(i, s.name) for i, s in enumerate(spec.sensors)]
    records = tally_of(records)
    rows = _layer_rows(spec, records, step)
    tries = sum(n for _, n in rows)
    default = step.operator.actions[0] if step.operator.actions else None
    successes = sum(n for r, n in rows if r.success)
    if successes < min_samples:
        made = sum(n for r, n in rows if r.success and r.action == default)
        root = Leaf("1", default, tries, made)
        note = f"only {successes} successes in the layer's context; the layer issues {default}"
        return Tree(str(step.literal), root, tries, 0.0), note
    tree = learn_counted_tree(
        str(step.literal),
        features,
        rows,
        spec.settings.tree_max_depth,
        min_samples,
        default,
        spec.settings.tree_min_gain,
        spec.settings.tree_prior_tries,
        records.kept(spec, ("layer rows", step.literal, step.condition), TreeMemo),
    )
    return tree, f"learned from {tries} tries in the layer's context"


def outcome_table(spec: Spec, records: Records) -> dict[str, list[Value]]:
    """Per (low-level action, sensor, value before): the values seen after it.

    The emitted Controller checks each movement against this table; a value outside it is a
    contradicted movement (docs/decisions.md: such a table flagged a swapped-turn fault best).
    """
    low = {a.name for a in spec.actions if a.level == LOW}
    # Counted per distinct movement: a log repeats few of them many times.
    modelled = [j for j, s in enumerate(spec.sensors) if not s.history]

    def count(counts: dict[tuple[str, int, Value], Counter[Value]], move: Move, n: int) -> None:
        start, action, end = move
        if action not in low:
            return
        for j in modelled:
            seen = counts.get((action, j, start[j]))
            if seen is None:
                seen = counts[(action, j, start[j])] = Counter()
            seen[end[j]] += n

    counts: dict[tuple[str, int, Value], Counter[Value]] = tally_of(records).fold(
        spec, ("outcome table",), dict, count
    )
    table: dict[str, list[Value]] = {}
    for (action, j, before), seen in sorted(
        counts.items(), key=lambda kv: (kv[0][0], kv[0][1], str(kv[0][2]))
    ):
        total = sum(seen.values())
        if total < spec.settings.prediction_min_tries:
            continue
        share = spec.settings.prediction_min_share
        allowed = [v for v, c in seen.items() if c >= 2 and c / total >= share]
        table[f"{action}|{spec.sensors[j].name}|{before}"] = sorted(allowed, key=str)
    return table


def chain_layers(
    spec: Spec, records: Records, chain: Chain
) -> tuple[tuple[Layer, ...], tuple[tuple[str, str], ...]]:
    """One layer per step of the chain, highest priority first, and a note per learned tree.

    A known operator's layer issues its action; a learned one's issues what its tree learned
    in the layer's context; a given invariant has no layer (it holds through its condition's).
    """
    records = tally_of(records)  # counted once for every layer's tree
    layers: list[Layer] = []
    notes: list[tuple[str, str]] = []
    for step in chain.steps:
        op: Operator = step.operator
        if op.source == "given":
            continue
        name = f"achieve {step.literal}"
        if op.source == "known":
            layers.append(
                Layer(len(layers), name, step.condition, step.literal, op.name, action=op.actions[0])
            )
            continue
        tree, note = _tree_for(spec, records, step)
        notes.append((name, note))
        layers.append(Layer(len(layers), name, step.condition, step.literal, op.name, tree=tree))
    return tuple(layers), tuple(notes)


def assemble_network(
    spec: Spec,
    records: Records,
    chain: Chain,
    layers: Sequence[Layer],
    complete: bool | None = None,
    escape: bool = True,
) -> Network:
    """The network of `layers` with what the emitted controller needs besides: the fallback,
    the outcome table it checks movements against, the limit-cycle escape learned from the
    data (the escape when the spec names none, the escape for a cycle noticed again at once
    when it names one; without `escape`, none: the caller grows it when it needs it,
    EscapeLater), and the metadata it carries."""
    settings = spec.settings
    fallback = settings.fallback or None
    records = tally_of(records)  # counted once for the table and the escape
    metadata: dict[str, object] = {
        "spec": spec.name,
        "spec_sha256": spec.source_sha256,
        "transitions": records.records,
        "reflexc_version": __version__,
        "parameters": dict(sorted(asdict(settings).items())),
        "complete_chain": chain.complete if complete is None else complete,
        "planner": settings.planner,
        "restart_fraction": settings.restart_fraction,
        "cycle_escape": settings.cycle_escape,
        "cycle_escape_moves": settings.cycle_escape_moves,
        "cycle_repeats": settings.cycle_repeats,
        "check_episodes": settings.check_episodes,
        "check_episode_min": settings.check_episode_min,
        "check_episodes_needed": settings.check_episodes_needed,
        "predictions": outcome_table(spec, records),
    }
    return Network(
        sensors=spec.sensors_ir(),
        actions=spec.action_names,
        goal=spec.goal,
        layers=tuple(layers),
        fallback=fallback,
        metadata=metadata,
        escape=learn_escape(spec, records) if escape else None,
    )
