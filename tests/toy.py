"""A tiny hand-made robot with known dynamics, for testing the learner, planner and executor.

The robot faces a target: it must turn until the target is straight ahead (angle 0), then
drive to it (distance 0). Driving while off-target bumps it (bump 1); a bumped robot cannot
turn and must back off first. The chain the method must find is therefore
    achieve distance=0 IF angle=0, bump=0  >  achieve angle=0 IF bump=0  >  achieve bump=0.
"""

from __future__ import annotations

import random

from reflexc.ir import EQ, Literal, Pattern, Quantization, Record
from reflexc.spec.model import BOOL, CONTINUOUS, DISCRETE, LOW, Action, Parameters, Sensor, Spec

SIGN = Quantization("sign", deadband=0.1)
NEAR = Quantization("bins", thresholds=(0.5,), labels=("0", "+"))


def toy_spec(**params: object) -> Spec:
    return Spec(
        name="toy",
        description="turn to a target and drive to it",
        sensors=(
            Sensor("prev", DISCRETE, (0, 1, 2, 3, 4), index=0, history=True),
            Sensor("bump", BOOL, (0, 1), index=1),
            Sensor("angle", CONTINUOUS, SIGN.classes, index=2, quantization=SIGN),
            Sensor("distance", CONTINUOUS, NEAR.classes, index=3, quantization=NEAR, goal=True),
        ),
        actions=tuple(Action(a, LOW) for a in ("TL", "TR", "MF", "MB")),
        events=(),
        goal=Pattern((Literal("distance", EQ, ("0",)),)),
        parameters=Parameters(dict(params)),  # type: ignore[arg-type]
    )


def step(state: tuple, action: str, rng: random.Random) -> tuple:
    prev, bump, angle, dist = state
    code = {"TL": 1, "TR": 2, "MF": 3, "MB": 4}[action]
    if action in ("TL", "TR"):
        if bump == 0:
            if action == "TL":
                angle = {"+": "0", "0": "-", "-": "-"}[angle] if rng.random() < 0.9 else angle
            else:
                angle = {"-": "0", "0": "+", "+": "+"}[angle] if rng.random() < 0.9 else angle
    elif action == "MF":
        if bump == 0:
            if angle == "0":
                dist = "0"
            elif rng.random() < 0.6:
                bump = 1
    elif action == "MB":
        bump = 0
    return (code, bump, angle, dist)


def toy_records(n: int, seed: int) -> list[Record]:
    rng = random.Random(seed)
    records = []
    state: tuple = (0, 0, "+", "+")
    for i in range(n):
        if state[3] == "0" or i % 12 == 0:
            state = (0, rng.choice((0, 1)), rng.choice(("-", "0", "+")), "+")
        action = rng.choice(("TL", "TR", "MF", "MB"))
        after = step(state, action, rng)
        records.append(Record(state, action, after, i // 12, i % 12))
        state = after
    return records
