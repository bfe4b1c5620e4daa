"""Same seed, same problem: the rover's generated problems with this checkout and another, and their speed.

    .venv/bin/python bench/problems_identical.py --ref main
    .venv/bin/python bench/problems_identical.py --ref main --seeds 500 --rounds 5

For each set of generation parameters below (the defaults, more obstacles, the big_obstacles
fault's larger ones, both, a larger field), generates the problems of seeds 0..N-1 (`--seeds`,
2000) with this checkout and with the other one (`--old`: a checkout; otherwise `git archive`
of `--ref` into a temporary folder), each in its own process, and compares sha256 digests of
their reprs (every coordinate, to the last digit). A draft the solvability test judges
differently changes the problem kept, so equal digests mean equal answers on every draft: the
lines say how many drafts were judged and how many refused. The times are CPU ms per problem;
with `--rounds R` the default parameters run R times more, in turns, and the fastest of each
checkout is kept. Exits 1 when any digest differs.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from compile_identical import checkout_of  # noqa: E402  (bench/compile_identical.py's other checkout)

# GenerationParams fields by name; {} is the defaults (the rover spec's).
PARAMS: dict[str, dict[str, Any]] = {
    "default": {},
    "3+4 obstacles": {"known_obstacles": 3, "unknown_obstacles": 4},
    "big obstacles": {"obstacle_scale": 1.6},
    "3+3 big": {"known_obstacles": 3, "unknown_obstacles": 3, "obstacle_scale": 1.6},
    "4 m field, 5+5": {"field": 4.0, "known_obstacles": 5, "unknown_obstacles": 5, "min_leg": 2.0},
}

# Run in the checkout under test: generate_problem over the seeds, the solvability test counted.
CHILD = """
import hashlib, json, sys, time
import reflexc.robots.rover.world as world

params = world.GenerationParams(**json.loads(sys.argv[1]))
judged = [0, 0]
solvable = world.solvable

def counted(*args, **kwargs):
    answer = solvable(*args, **kwargs)
    judged[answer] += 1
    return answer

world.solvable = counted
seeds = range(int(sys.argv[2]))
start = time.process_time()
text = "\\n".join(repr(world.generate_problem(seed, params)) for seed in seeds)
ms = (time.process_time() - start) / len(seeds) * 1e3
print(json.dumps({"digest": hashlib.sha256(text.encode()).hexdigest(), "drafts": sum(judged),
                  "refused": judged[0], "ms": ms}))
"""


def generated(checkout: Path, params: dict[str, Any], seeds: int) -> dict[str, Any]:
    """The digest, drafts judged, drafts refused and CPU ms per problem of one checkout, in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    command = [sys.executable, "-c", CHILD, json.dumps(params), str(seeds)]
    done = subprocess.run(command, env=env, cwd=checkout, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"generating {params} in {checkout} failed:\n{done.stderr}")
    result: dict[str, Any] = json.loads(done.stdout.splitlines()[-1])
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", type=Path, help="a checkout of the code to compare with")
    ap.add_argument("--ref", default="main", help="without --old: the commit to compare with")
    ap.add_argument("--seeds", type=int, default=2000, help="seeds 0..N-1")
    ap.add_argument("--rounds", type=int, default=0, help="more timed runs of the default parameters")
    args = ap.parse_args()
    differ = 0
    with tempfile.TemporaryDirectory() as tmp_name:
        old = args.old if args.old is not None else checkout_of(args.ref, Path(tmp_name))
        print(f"load {os.getloadavg()[0]:.2f}; seeds 0..{args.seeds - 1}; CPU ms per problem")
        print(
            f"{'parameters':<16} {'old ms':>7} {'new ms':>7} {'ratio':>6} {'drafts':>7} {'refused':>7}  digest"
        )
        best: dict[str, float] = {}
        for name, params in PARAMS.items():
            before, after = generated(old, params, args.seeds), generated(ROOT, params, args.seeds)
            same = all(before[k] == after[k] for k in ("digest", "drafts", "refused"))
            differ += not same
            if name == "default":
                best = {"old": before["ms"], "new": after["ms"]}
            print(
                f"{name:<16} {before['ms']:>7.2f} {after['ms']:>7.2f} {after['ms'] / before['ms']:>6.2f} "
                f"{after['drafts']:>7} {after['refused']:>7}  {'identical' if same else 'DIFFERS'}",
                flush=True,
            )
        for _ in range(args.rounds):
            best["old"] = min(best["old"], generated(old, {}, args.seeds)["ms"])
            best["new"] = min(best["new"], generated(ROOT, {}, args.seeds)["ms"])
        if args.rounds:
            print(
                f"default, fastest of {args.rounds + 1}: old {best['old']:.2f} ms, new {best['new']:.2f} ms, "
                f"ratio {best['new'] / best['old']:.2f}; load {os.getloadavg()[0]:.2f}"
            )
        print(f"{len(PARAMS) - differ} of {len(PARAMS)} parameter sets identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
