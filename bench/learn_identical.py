"""Same seed, same bytes: the networks `reflexc learn` makes with this checkout and another.

    .venv/bin/python bench/learn_identical.py --ref main
    .venv/bin/python bench/learn_identical.py --ref main --specs rover --sizes 600 6000 --seeds 1

For every bundled spec, size and seed, runs reflexc.runs.learn.learn the way bench/all.py's
learn rows do (directed, 400 random first, rounds of 100; `--strategy`, `--random-first`,
`--round-size` and `--fault`/`--fault-at` change that) with this checkout and with the other one (`--old`: a checkout;
otherwise `git archive` of `--ref` into a temporary folder), each in its own process, and
compares sha256 digests of: the final network's controller.py (emit_python), its
knowledge.json (knowledge_to_json), the transitions made, and every round's controller.py in
turn (the knowledge each round moved by). Prints one line per run and exits 1 when any
digest differs. `--cache FILE` keeps the other checkout's digests, by commit, and reuses them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from compile_identical import checkout_of  # noqa: E402  (bench/compile_identical.py's other checkout)

SPECS = ("rover", "courier", "gripper", "thermostat", "doorkey")
DIGESTS = ("controller", "knowledge", "transitions", "rounds")

# Run in the checkout under test: only what every checkout of learn has.
CHILD = """
import hashlib, json, sys
from reflexc.emit.python import emit_python
from reflexc.logs.jsonl import transition_line
from reflexc.plan.store import knowledge_to_json
from reflexc.runs.learn import learn
from reflexc.spec import load_spec

spec_path, size, seed, strategy, random_first, round_size, fault, fault_at = sys.argv[1:]
rounds = hashlib.sha256()

def on_knowledge(spent, knowledge):
    rounds.update(f"{spent}\\n".encode())
    rounds.update(emit_python(knowledge.network).encode())

raw, knowledge, _ = learn(
    load_spec(spec_path), int(size), int(seed), random_first=int(random_first),
    round_size=int(round_size), strategy=strategy, on_knowledge=on_knowledge,
    fault=fault or None, fault_at=int(fault_at) if fault else None,
)
sha = lambda text: hashlib.sha256(text.encode()).hexdigest()
print(json.dumps({
    "controller": sha(emit_python(knowledge.network)),
    "knowledge": sha(knowledge_to_json(knowledge)),
    "transitions": sha("\\n".join(transition_line(t) for t in raw)),
    "rounds": rounds.hexdigest(),
}))
"""


def digests(
    checkout: Path, spec: str, size: int, seed: int, args: argparse.Namespace
) -> tuple[dict[str, str], float]:
    """The digests of one learn with `checkout`'s code, in a fresh process; and its wall time."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    how = [args.strategy, str(args.random_first), str(args.round_size), args.fault, str(args.fault_at)]
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(ROOT / f"specs/{spec}.rfx"), str(size), str(seed), *how],
        env=env,
        cwd=checkout,
        capture_output=True,
        text=True,
    )
    if done.returncode != 0:
        sys.exit(f"learn {spec} {size} seed {seed} in {checkout} failed:\n{done.stderr}")
    return json.loads(done.stdout.splitlines()[-1]), time.perf_counter() - start


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", type=Path, help="a checkout of the code to compare with")
    ap.add_argument("--ref", default="main", help="without --old: the commit to compare with")
    ap.add_argument("--specs", nargs="+", default=list(SPECS), choices=SPECS)
    ap.add_argument("--sizes", type=int, nargs="+", default=[600, 2000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--strategy", default="directed")
    ap.add_argument("--random-first", type=int, default=400)
    ap.add_argument("--round-size", type=int, default=100)
    ap.add_argument(
        "--fault", default="", help="the robot's fault to apply (one of its FAULTS), as --fault-at says"
    )
    ap.add_argument("--fault-at", type=int, default=0, help="with --fault: after this many transitions")
    ap.add_argument("--cache", type=Path, help="keep --ref's digests in this JSON file and reuse them")
    args = ap.parse_args()
    cache: dict[str, dict[str, str]] = {}
    commit = ""
    if args.cache is not None and args.old is None:
        rev = subprocess.run(
            ["git", "rev-parse", args.ref], cwd=ROOT, check=True, capture_output=True, text=True
        )
        commit = rev.stdout.strip()
        if args.cache.exists():
            cache = json.loads(args.cache.read_text(encoding="utf-8"))
    with tempfile.TemporaryDirectory() as tmp_name:
        old = args.old if args.old is not None else checkout_of(args.ref, Path(tmp_name))
        differ = runs = 0
        print(f"{'learn':<24} {'old s':>7} {'new s':>7} {'ratio':>6}  digests")
        for spec in args.specs:
            for seed in args.seeds:
                for size in args.sizes:
                    how = (
                        f"{args.strategy} {args.random_first} {args.round_size} {args.fault} {args.fault_at}"
                    )
                    key = f"{commit} {spec} {size} {seed} {how}"
                    if commit and key in cache:
                        before, old_s = cache[key], float("nan")
                    else:
                        before, old_s = digests(old, spec, size, seed, args)
                        if commit:
                            cache[key] = before
                            args.cache.write_text(json.dumps(cache, indent=1) + "\n", encoding="utf-8")
                    after, new_s = digests(ROOT, spec, size, seed, args)
                    same = [before[d] == after[d] for d in DIGESTS]
                    runs += 1
                    differ += not all(same)
                    verdict = ", ".join(
                        f"{d} {'identical' if s else 'DIFFERS'}" for d, s in zip(DIGESTS, same)
                    )
                    print(
                        f"{f'{spec}-{size}-s{seed}':<24} {old_s:>7.2f} {new_s:>7.2f} {new_s / old_s:>6.2f}  {verdict}",
                        flush=True,
                    )
        print(f"{runs - differ} of {runs} learns byte-identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
