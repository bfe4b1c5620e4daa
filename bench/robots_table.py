"""One table across robots: what reflexc learns on each bundled robot, beside its references.

    .venv/bin/python bench/robots_table.py --robots rover gripper thermostat courier doorkey \\
        --compile 1000 3000 10000 --learn 600 1000 3000 --seeds 1 2 3 4 5 --problems 200 \\
        --jobs 2 --json docs/data/robots.json

Per robot and seed, on the same `--problems` fresh evaluation problems: the controller
compiled from N random movements (`reflexc collect` + `reflexc compile`), the controller of
`reflexc learn` after N transitions (directed strategy, its defaults), the robot's scripted
reference policy (it reads the true state: the ceiling), a uniformly random controller, and
tabular Q-learning trained on as many transitions as the largest `--learn`. Each cell is
solved problems and movements per solved problem. `--json` merges the rows into the file
(robot by robot, so robots can be run apart); `make results` renders them in
docs/results.md.

`--verify-only` measures again what `reflexc verify` says of each cell's knowledge and
nothing else: the same collections and `learn` runs (so the same knowledge, checked by the
chains found), no evaluation; it updates the verify figures of the rows already in `--json`.
It is for a change to verify alone (a controller it does not change keeps its scores).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from reflexc.files import write_text_atomic
from reflexc.pipeline import compile_raw, verify_raw
from reflexc.robots.collect import collect
from reflexc.runs.curve import Score, eval_seeds, learned_score, qlearning_score, reference_scores
from reflexc.runs.learn import learn
from reflexc.spec import load_spec
from reflexc.spec.model import Spec


def _cell(score: Score) -> dict[str, Any]:
    return {
        "solved": score.solved,
        "problems": score.problems,
        "movements": round(score.mean_movements, 2),
        "commands": round(score.mean_commands, 2),
    }


def _verified(spec: Spec, knowledge: Any, raw: Any) -> dict[str, Any]:
    """What verify finds under the learned outcome model: the states the robot can get into
    from those the data visited, how many reach the goal, and the cycles with no way out (and
    how many of them the data never made)."""
    model = verify_raw(spec, knowledge, raw).model
    if model is None:
        return {}
    return {
        "entered": model.entered,
        "entered_reach": model.entered_reach,
        "model_cycles": len(model.traps),
        # the cycles from none of whose states the data made the network's action: the model's
        "model_cycles_never_made": sum(trap.tries == 0 for trap in model.traps),
    }


def with_parameters(spec: Spec, overrides: dict[str, str]) -> Spec:
    """The spec with these learning parameters set (none: as the spec sets them)."""
    if not overrides:
        return spec
    values = {**spec.parameters.values, **overrides}
    return dataclasses.replace(spec, parameters=dataclasses.replace(spec.parameters, values=values))


def run_seed(
    spec_path: str,
    seed: int,
    sizes: list[int],
    learn_sizes: list[int],
    problems: int,
    overrides: dict[str, str] | None = None,
    evaluate: bool = True,
) -> dict[str, Any]:
    """Every row of one robot and one seed; without `evaluate`, each cell's verify figures and
    chain alone (no problem is run)."""
    spec = with_parameters(load_spec(spec_path), overrides or {})
    seeds = eval_seeds(seed, problems)
    row: dict[str, Any] = {"seed": seed, "compile": {}, "learn": {}, "complete": {}}
    start = time.perf_counter()
    raw = list(collect(spec, max(sizes), seed)) if sizes else []
    cells = [("compile", n, raw[:n], compile_raw(spec, raw[:n])) for n in sizes]
    for n in learn_sizes:
        raw_n, knowledge, _ = learn(spec, n, seed, random_first=400, round_size=100, strategy="directed")
        cells.append(("learn", n, raw_n, knowledge))
    for kind, n, data, knowledge in cells:
        scored = _cell(learned_score(spec, knowledge, seeds)) if evaluate else {}
        row[kind][str(n)] = {**scored, **_verified(spec, knowledge, data)}
        row["complete"][f"{kind} {n}"] = knowledge.complete
    if evaluate:
        random_score, scripted = reference_scores(spec, seed, problems)
        row["random"] = _cell(random_score)
        row["scripted"] = _cell(scripted)
        q_size = max(learn_sizes) if learn_sizes else max(sizes)
        row["qlearning"] = {**_cell(qlearning_score(spec, q_size, seed, seeds)), "transitions": q_size}
    row["seconds"] = round(time.perf_counter() - start, 1)
    return row


def reverified(old: dict[str, Any], new: dict[str, Any], where: str) -> dict[str, Any]:
    """The row `old` with verify's figures of `new` (the same cells, the same chains found)."""
    if old["complete"] != {k: v for k, v in new["complete"].items() if k in old["complete"]}:
        raise SystemExit(f"{where}: the chains found differ from the row's: not the knowledge it scored")
    out = json.loads(json.dumps(old))
    for kind in ("compile", "learn"):
        for n, figures in new[kind].items():
            if n not in out[kind]:
                raise SystemExit(f"{where}: the row has no {kind} {n} to update; measure it whole first")
            out[kind][n].update(figures)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--robots", nargs="+", default=["rover", "gripper", "thermostat", "courier", "doorkey"])
    ap.add_argument("--compile", type=int, nargs="*", default=[1000, 3000, 10000], dest="sizes")
    ap.add_argument("--learn", type=int, nargs="*", default=[600, 1000, 3000], dest="learn_sizes")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--problems", type=int, default=200)
    ap.add_argument("--jobs", type=int, default=1, help="processes, one (robot, seed) each")
    ap.add_argument("--json", help="merge the rows into this JSON file")
    ap.add_argument(
        "--planner",
        choices=["chain", "policy"],
        help="override the specs' planner; the rows are filed as 'ROBOT (planner P)'",
    )
    ap.add_argument(
        "--generalizer",
        choices=["contrast", "dropping"],
        help="override the specs' generalizer ('dropping': the paper's rule, the faithful baseline)",
    )
    ap.add_argument(
        "--verify-only",
        action="store_true",
        help="measure verify's figures again and update them in --json's rows (no evaluation)",
    )
    args = ap.parse_args()
    if args.verify_only and not (args.json and Path(args.json).exists()):
        ap.error("--verify-only updates the rows of an existing --json file")
    overrides = {k: v for k, v in (("planner", args.planner), ("generalizer", args.generalizer)) if v}
    tasks = [(robot, seed) for robot in args.robots for seed in args.seeds]
    results: dict[str, list[dict[str, Any]]] = {robot: [] for robot in args.robots}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        futures = {
            pool.submit(
                run_seed,
                f"specs/{robot}.rfx",
                seed,
                args.sizes,
                args.learn_sizes,
                args.problems,
                overrides,
                not args.verify_only,
            ): (
                robot,
                seed,
            )
            for robot, seed in tasks
        }
        for future, (robot, seed) in futures.items():
            row = future.result()
            results[robot].append(row)
            if args.verify_only:
                cells = " ".join(
                    f"{kind} {k}:{v.get('model_cycles')} cycles"
                    for kind in ("compile", "learn")
                    for k, v in row[kind].items()
                )
                print(f"{robot} seed {seed}: {cells} ({row['seconds']} s)", flush=True)
                continue
            cells = " ".join(
                [f"compile {k}:{v['solved']}" for k, v in row["compile"].items()]
                + [f"learn {k}:{v['solved']}" for k, v in row["learn"].items()]
            )
            print(
                f"{robot} seed {seed}: {cells} scripted:{row['scripted']['solved']} random:{row['random']['solved']} "
                f"q:{row['qlearning']['solved']} ({row['seconds']} s)",
                flush=True,
            )
    if args.json:
        path = Path(args.json)
        doc = json.loads(path.read_text(encoding="utf-8")) if path.exists() else {"robots": {}}
        # One line per distinct run: robots (and planners) run apart each add theirs.
        command = " ".join([".venv/bin/python bench/robots_table.py", *sys.argv[1:]])
        lines = [line for line in str(doc.get("command", "")).split("\n") if line]
        doc["command"] = "\n".join(lines if command in lines else [*lines, command])
        for robot, rows in results.items():
            named = ", ".join(f"{k} {v}" for k, v in overrides.items())
            key = f"{robot} ({named})" if named else robot
            if args.verify_only:
                if key not in doc["robots"]:
                    raise SystemExit(f"{path}: no rows of {key} to update; measure it whole first")
                stored = {r["seed"]: r for r in doc["robots"][key]["rows"]}
                for row in rows:
                    if row["seed"] not in stored:
                        raise SystemExit(
                            f"{path}: {key} has no row of seed {row['seed']}; measure it whole first"
                        )
                    stored[row["seed"]] = reverified(stored[row["seed"]], row, f"{key} seed {row['seed']}")
                doc["robots"][key]["rows"] = [stored[seed] for seed in sorted(stored)]
                continue
            doc["problems"] = args.problems
            doc["robots"][key] = {
                "compile": args.sizes,
                "learn": args.learn_sizes,
                "rows": sorted(rows, key=lambda r: r["seed"]),
            }
        write_text_atomic(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
