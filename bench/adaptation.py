"""Adaptation: success against transitions when the robot changes mid-run, for each fault.

    .venv/bin/python bench/adaptation.py --transitions 5000 --fault-at 2000 --seed 1 \
        --problems 40 --json docs/data/adaptation.json --plot docs/img/adaptation.svg

For each fault of reflexc.robots.rover.FAULTS (and a healthy run for reference) it runs the learning
loop (`reflexc learn --fault NAME --fault-at N`), and after every re-learning emits the
controller module, imports it and drives the rover with it on `--problems` fresh problems,
on the robot as it is at that moment (with the fault from `--fault-at` on). It prints, per
fault: the success just before and just after the fault, when knowledge checking discarded
the data (detection, in transitions after the fault), and the first checkpoint after the
fault with success at 95% or more (recovery). One process per fault (`--jobs`).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import sys

from reflexc.files import write_text_atomic
from reflexc.plan.network import Knowledge
from reflexc.robots.rover import FAULTS
from reflexc.runs.curve import eval_seeds, learned_score
from reflexc.runs.learn import learn
from reflexc.spec import load_spec

TARGET = 0.95


def run(job: tuple[str, str | None, int, int, int, int, int, int, str, int]) -> dict[str, object]:
    spec_path, fault, transitions, fault_at, seed, problems, round_size, random_first, strategy, every = job
    spec = load_spec(spec_path)
    checkpoints: list[dict[str, object]] = []
    last = [-every]

    def measure(spent: int, knowledge: Knowledge) -> None:
        if spent - last[0] < every and spent != fault_at:
            return  # measure about every `every` transitions, and right at the fault
        last[0] = spent
        now = fault if fault is not None and spent >= fault_at else None
        score = learned_score(spec, knowledge, eval_seeds(seed, problems), fault=now)
        checkpoints.append(
            {
                "spent": spent,
                "kept": knowledge.transitions,
                "faulty": now is not None,
                "success": score.success_rate,
                "movements": round(score.mean_movements, 1),
            }
        )

    _, _, rounds = learn(
        spec,
        transitions,
        seed,
        random_first=random_first,
        round_size=round_size,
        strategy=strategy,
        fault=fault,
        fault_at=fault_at if fault else None,
        on_knowledge=measure,
    )
    events = [{"spent": r.spent, "event": r.event} for r in rounds if r.event]
    restarts = [r.spent for r in rounds if "restart" in r.event and r.spent >= fault_at]
    after = [c for c in checkpoints if int(c["spent"]) >= fault_at]  # type: ignore[call-overload]
    before = [c for c in checkpoints if int(c["spent"]) < fault_at]  # type: ignore[call-overload]
    back = next((c for c in after if float(c["success"]) >= TARGET), None)  # type: ignore[arg-type]
    return {
        "fault": fault or "none",
        "seed": seed,
        "fault_at": fault_at,
        "checkpoints": checkpoints,
        "events": events,
        "success_before": before[-1]["success"] if before else None,
        "success_after": after[0]["success"] if after else None,
        "detected_after": restarts[0] - fault_at if restarts else None,
        "recovered_after": int(back["spent"]) - fault_at if back else None,  # type: ignore[call-overload]
        "final_success": checkpoints[-1]["success"] if checkpoints else None,
    }


def plot(results: list[dict[str, object]], path: str) -> None:
    from matplotlib.figure import Figure

    from reflexc.runs.render import save_figure

    fig = Figure(figsize=(10, 2.4 * ((len(results) + 1) // 2)))
    for i, res in enumerate(results):
        ax = fig.add_subplot((len(results) + 1) // 2, 2, i + 1)
        cps = res["checkpoints"]
        assert isinstance(cps, list)
        ax.plot([c["spent"] for c in cps], [100 * c["success"] for c in cps], "o-", color="tab:blue")
        if res["fault"] != "none":
            ax.axvline(int(res["fault_at"]), color="tab:red", linestyle="--", linewidth=1)  # type: ignore[call-overload]
        events = res["events"]
        assert isinstance(events, list)
        for e in events:
            if "restart" in e["event"]:
                ax.axvline(e["spent"], color="tab:orange", linestyle=":", linewidth=1)
        ax.axhline(100 * TARGET, color="grey", linewidth=0.5)
        ax.set_ylim(-5, 105)
        ax.set_title(f"{res['fault']} (seed {res['seed']})", fontsize=9)
        ax.set_ylabel("success %", fontsize=8)
        ax.set_xlabel("transitions (red: fault, orange: data discarded)", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    save_figure(fig, path, creator="reflexc bench/adaptation.py")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--spec", default="specs/rover.rfx")
    ap.add_argument("--transitions", type=int, default=5000)
    ap.add_argument("--fault-at", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--problems", type=int, default=40)
    ap.add_argument("--round-size", type=int, default=500)
    ap.add_argument("--random-first", type=int, default=1000)
    ap.add_argument("--strategy", default="loop", help="reflexc learn --strategy")
    ap.add_argument(
        "--every", type=int, default=0, help="measure at most every this many transitions (0: each)"
    )
    ap.add_argument("--faults", nargs="+", default=["none", *FAULTS], help="'none': a healthy run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", help="write the results to this JSON file")
    ap.add_argument("--plot", help="write success against transitions to this .svg or .png")
    args = ap.parse_args()
    for f in args.faults:
        if f != "none" and f not in FAULTS:
            ap.error(f"unknown fault {f!r}; the rover has {', '.join(FAULTS)}")
    jobs = [
        (
            args.spec,
            None if f == "none" else f,
            args.transitions,
            args.fault_at,
            args.seed,
            args.problems,
            args.round_size,
            args.random_first,
            args.strategy,
            args.every,
        )
        for f in args.faults
    ]
    with multiprocessing.get_context("spawn").Pool(args.jobs) as pool:
        results = pool.map(run, jobs)
    print("fault          before  after  detected  recovered  final")
    for res in results:

        def show(value: object, pct: bool = False) -> str:
            if value is None:
                return "-"
            return f"{100 * float(value):.0f}%" if pct else f"+{value}"  # type: ignore[arg-type]

        print(
            f"{res['fault']:<14} {show(res['success_before'], True):>6} {show(res['success_after'], True):>6}"
            f" {show(res['detected_after']):>9} {show(res['recovered_after']):>10} {show(res['final_success'], True):>6}"
        )
        for e in res["events"]:  # type: ignore[attr-defined]
            print(f"    {e['spent']}: {e['event']}")
    if args.json:
        write_text_atomic(args.json, json.dumps(results, indent=1) + "\n")
    if args.plot:
        plot(results, args.plot)
    return 0


if __name__ == "__main__":
    sys.exit(main())
