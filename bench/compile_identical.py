"""Same logs, same bytes: knowledge.json, controller.py and report.md of this checkout and another.

    .venv/bin/python bench/compile_identical.py                 # against commit 318aa0c
    .venv/bin/python bench/compile_identical.py --ref main --sizes 500 5000 --seeds 1 2 3

For every bundled spec (the rover, the courier, the gripper with its policy planner, the
thermostat, the door-key grid) and every seed, collects the largest size once with this
checkout's collector (`reflexc collect`), cuts it to each size (the header and the first N
transitions), and runs `reflexc compile` on it with this checkout and with the other one (`--old`: a checkout;
otherwise `git archive` of `--ref` into a temporary folder), each in its own process. The two
knowledge.json, controller.py and report.md must be equal byte for byte. `--repeat-to N` adds
the rover's log repeated to N transitions (episodes renumbered), as bench/all.py compiles it;
`--log SPEC=PATH` adds a log of one's own.
Prints one line per compile and exits 1 when any file differs.
"""

from __future__ import annotations

import argparse
import filecmp
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SPECS = ("rover", "courier", "gripper", "thermostat", "doorkey")
COMPARED = ("knowledge.json", "controller.py", "report.md")
RUN = "import sys; from reflexc.cli import main; sys.argv[0] = 'reflexc'; sys.exit(main())"


def reflexc(checkout: Path, *args: str) -> float:
    """Run `reflexc ARGS` from `checkout` in a fresh process; its wall time."""
    env = dict(os.environ, PYTHONPATH=str(checkout))
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", RUN, *args], env=env, cwd=checkout, capture_output=True, text=True
    )
    if done.returncode != 0:
        sys.exit(f"reflexc {' '.join(args)} in {checkout} failed:\n{done.stderr}")
    return time.perf_counter() - start


def checkout_of(ref: str, into: Path) -> Path:
    """The files of commit `ref` (`git archive`), unpacked into a new folder `into`/old."""
    old = into / "old"
    old.mkdir()
    archive = subprocess.run(["git", "archive", ref], cwd=ROOT, check=True, capture_output=True)
    subprocess.run(["tar", "-x", "-C", str(old)], input=archive.stdout, check=True)
    return old


def cut(log: Path, size: int, out: Path) -> None:
    """The header and the first `size` transitions of `log`."""
    with log.open(encoding="utf-8") as src, out.open("w", encoding="utf-8") as dst:
        for i, line in enumerate(src):
            if i > size:
                break
            dst.write(line)


def repeated(log: Path, size: int, out: Path) -> None:
    """`log` repeated to `size` transitions, each copy's episodes after the last copy's."""
    lines = log.read_text(encoding="utf-8").splitlines()
    head, body = lines[0], [json.loads(line) for line in lines[1:]]
    episodes = max(t["episode"] for t in body) + 1
    written = 0
    with out.open("w", encoding="utf-8") as dst:
        dst.write(head + "\n")
        for k in range(size // len(body) + 1):
            for t in body:
                if written == size:
                    return
                dst.write(
                    json.dumps(dict(t, episode=t["episode"] + k * episodes), separators=(",", ":")) + "\n"
                )
                written += 1


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old", type=Path, help="a checkout of the code to compare with")
    ap.add_argument("--ref", default="318aa0c", help="without --old: the commit to compare with")
    ap.add_argument("--specs", nargs="+", default=list(SPECS), choices=SPECS)
    ap.add_argument("--sizes", type=int, nargs="+", default=[300, 2000, 12000])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--repeat-to", type=int, nargs="*", default=[], help="the rover's log repeated to N")
    ap.add_argument("--logs", type=Path, help="keep the collected logs here and reuse them")
    ap.add_argument(
        "--log",
        nargs="*",
        default=[],
        metavar="SPEC=PATH",
        help="more logs to compile, such as rover=big.jsonl",
    )
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        old = args.old if args.old is not None else checkout_of(args.ref, tmp)
        logs = args.logs or tmp / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        cases: list[tuple[str, Path]] = []
        for name in args.specs:
            for seed in args.seeds:
                full = logs / f"{name}-{max(args.sizes)}-s{seed}.jsonl"
                if not full.exists():
                    reflexc(
                        ROOT,
                        "collect",
                        f"specs/{name}.rfx",
                        "--transitions",
                        str(max(args.sizes)),
                        "--seed",
                        str(seed),
                        "-o",
                        str(full),
                    )
                for size in sorted(args.sizes):
                    log = tmp / f"{name}-{size}-s{seed}.jsonl"
                    cut(full, size, log)
                    cases.append((name, log))
        base = logs / f"rover-{max(args.sizes)}-s{args.seeds[0]}.jsonl"
        for size in args.repeat_to:
            if "rover" in args.specs:
                log = tmp / f"rover-repeated-{size}.jsonl"
                repeated(base, size, log)
                cases.append(("rover", log))
        for extra in args.log:
            name, _, path = extra.partition("=")
            cases.append((name, Path(path)))
        differ = 0
        print(f"{'log':<28} {'old s':>7} {'new s':>7} {'ratio':>6}  files")
        for name, log in cases:
            outs = {}
            seconds = {}
            for label, checkout in (("old", old), ("new", ROOT)):
                out = tmp / "out" / label / log.stem
                seconds[label] = reflexc(
                    checkout,
                    "compile",
                    str(ROOT / f"specs/{name}.rfx"),
                    "--logs",
                    str(log),
                    "--allow-partial",
                    "-o",
                    str(out),
                )
                outs[label] = out
            same = [filecmp.cmp(outs["old"] / f, outs["new"] / f, shallow=False) for f in COMPARED]
            differ += not all(same)
            verdict = ", ".join(f"{f} {'identical' if s else 'DIFFERS'}" for f, s in zip(COMPARED, same))
            print(
                f"{log.stem:<28} {seconds['old']:>7.2f} {seconds['new']:>7.2f} "
                f"{seconds['new'] / seconds['old']:>6.2f}  {verdict}",
                flush=True,
            )
        print(f"{len(cases) - differ} of {len(cases)} compiles byte-identical")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
