"""report.md: what compiling learned, in words a designer can review."""

from __future__ import annotations

from reflexc.ir import tree_size
from reflexc.plan.network import Knowledge
from reflexc.plan.verify import Verification


# Long on purpose: the page, written top to bottom in the order report.md reads.
def report_markdown(k: Knowledge, verification: Verification | None = None) -> str:
    gen, chain, net = k.generalization, k.chain, k.network
    lines = [
        f"# Knowledge compiled for `{k.spec_name}`",
        "",
        f"- transitions: {k.transitions} ({gen.high_level_records} of high-level actions, whose effects are "
        f"known; {gen.explained_by_events} low-level ones explained by a known event and used only as failed tries)",
        f"- complete chain to the goal: {'yes' if chain.complete else 'NO'}",
        f"- layers: {len(net.layers)}",
    ]
    if k.policy is not None:
        lines.append(
            f"- planner: policy (the layers below are the policy's, not the chain's): {k.policy.summary}"
        )
    lines += [
        "",
        "## Parameters in force",
        "",
    ]
    params = net.metadata.get("parameters", {})
    assert isinstance(params, dict)
    lines += [f"- `{key}` = `{value!r}`" for key, value in params.items()]
    lines += ["", "## Subgoal chain (layer priority order, nearest the goal first)", ""]
    for i, step in enumerate(chain.steps):
        lines.append(
            f"{i}. achieve `{step.literal}` by `{step.operator.name}` ({step.operator.source}); "
            f"needs: {step.condition}; needed by: {step.needed_by or 'the goal'}"
        )
    if chain.missing:
        lines += ["", "## Missing for a complete chain", ""]
        lines += [
            f"- no operator achieves `{lit}` (needed by {by or 'the goal'})" for lit, by in chain.missing
        ]
    if chain.problems:
        lines += ["", "## Chain problems", ""]
        lines += [f"- {p}" for p in chain.problems]
    lines += [
        "",
        "## Learned transition groups",
        "",
        "| group | positives | tries | actions | preconditions kept | contradictions | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in gen.groups:
        kept = ", ".join(
            f"{c.literal} (safety: keeps its conditions {c.rate_with:.2f}/{c.rate_without:.2f})"
            if c.safety
            else f"{c.literal} ({c.share:.0%}, {c.rate_with:.2f}/{c.rate_without:.2f})"
            for c in g.candidates
            if c.kept
        )
        acts = ", ".join(f"{a}:{n}" for a, n in g.actions)
        contra = g.operator.contradictions if g.operator else ""
        lines.append(
            f"| `{g.name}` | {g.positives} | {g.tries} | {acts} | {kept or '-'} | {contra} | {g.warning} |"
        )
    lines += [
        "",
        "Each kept precondition shows (share of positives holding it, success rate with/without it); "
        "a safety condition, the share of tries that kept the movement's own conditions with/without it.",
        "",
    ]
    lines += ["## Layers and trees", ""]
    notes = dict(k.tree_notes)
    for layer in net.layers:
        how = f"action `{layer.action}`" if layer.action else "tree"
        lines.append(f"- **{layer.index}. {layer.name}** IF {layer.condition} -> {how}")
        if layer.tree is not None:
            lines.append(
                f"  - tree: {tree_size(layer.tree.root)} nodes, {layer.tree.training_rows} rows, "
                f"training accuracy on successes {layer.tree.training_accuracy:.0%}; {notes.get(layer.name, '')}"
            )
    named = net.metadata.get("cycle_escape")
    lines += ["", "## Limit-cycle escape (Controller.act)", ""]
    if named:
        lines.append(f"- the spec's `cycle_escape`: `{named}`")
        if net.escape is not None:
            lines.append(
                f"- for a cycle noticed again at once (the escape did not get the robot out), next: "
                f"a tree learned from the data, {tree_size(net.escape.root)} nodes over {net.escape.training_rows} "
                "movements; in each state, the action that most often left such a state without changing a "
                "goal sensor (`_escape` in controller.py)"
            )
        lines.append(
            "- a cycle noticed again while the robot stays caught gets an escape not issued yet: "
            "the above, then each action in the spec's order"
        )
    elif net.escape is not None:
        lines.append(
            f"- learned from the data (the spec names none): a tree of {tree_size(net.escape.root)} nodes "
            f"over {net.escape.training_rows} movements; in each state, the action that most often left "
            "such a state without changing a goal sensor (`_escape` in controller.py)"
        )
        lines.append(
            "- a cycle noticed again while the robot stays caught gets an escape not issued yet in "
            "the state noticed: the tree's answer there, then each action in the spec's order"
        )
    else:
        lines.append("- none: no movement in the data left a state without changing a goal sensor")
    if verification is not None:
        lines += ["", "## Verification", "", f"- {verification.summary()}"]
        lines += [f"- {trap.text()}" for trap in verification.traps]
        if verification.model is not None:
            lines.append(f"- {verification.model.summary()}")
            lines += [f"- under the model, {trap.text()}" for trap in verification.model.traps]
        lines += [f"- chain conflict: {clash}" for clash in verification.conflicts]
    return "\n".join(lines) + "\n"
