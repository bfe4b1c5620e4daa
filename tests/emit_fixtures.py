"""Small hand-made Networks for the code emitter's tests: a tiny one, a rover-like one, odd corners, a deep tree."""

from __future__ import annotations

from reflexc.ir import (
    ANY,
    EQ,
    IN,
    NE,
    UNCHANGED,
    Layer,
    Leaf,
    Literal,
    Network,
    Pattern,
    Quantization,
    SensorIR,
    Split,
    Tree,
)


def lit(sensor: str, op: str, *values: object) -> Literal:
    return Literal(sensor, op, tuple(values))  # type: ignore[arg-type]


def pat(*literals: Literal) -> Pattern:
    return Pattern(tuple(literals))


def tiny() -> Network:
    """Two sensors, two layers: the golden-file network."""
    sensors = (
        SensorIR("holding", (0, 1), goal=True),
        SensorIR("angle", ("-", "0", "+"), Quantization("sign", deadband=0.1)),
    )
    turn = Split(
        "1",
        "angle",
        (
            ("-", Leaf("1.1", "right", samples=5, successes=4)),
            ("+", Leaf("1.2", "left", samples=6, successes=6)),
        ),
        default=Leaf("1.3", None),
    )
    layers = (
        Layer(0, "grab it", pat(lit("angle", EQ, "0")), lit("holding", EQ, 1), "holding=1", action="grab"),
        Layer(1, "face it", pat(), lit("angle", EQ, "0"), "angle=0", tree=Tree("angle=0", turn)),
    )
    return Network(
        sensors,
        ("left", "right", "grab"),
        pat(lit("holding", EQ, 1)),
        layers,
        fallback=None,
        metadata={"spec": "tiny", "spec_sha256": "0" * 64, "transitions": 11, "reflexc_version": "0.1.0"},
    )


def rover() -> Network:
    """A toy rover: fetch a ball and bring it home; six layers, a high-level action, NE and IN literals."""
    sensors = (
        SensorIR("delivered", (0, 1), goal=True),
        SensorIR("carried", (0, 1)),
        SensorIR("seen", (0, 1)),
        SensorIR("tactile", (0, 1, 2)),
        SensorIR("angle", ("-", "0", "+"), Quantization("sign", deadband=0.25)),
        SensorIR(
            "dist",
            ("near", "mid", "far"),
            Quantization("bins", thresholds=(0.5, 2.0), labels=("near", "mid", "far")),
        ),
        SensorIR("prev_move", (0, 1, 2, 3), history=True),
    )
    approach = Split(
        "1",
        "tactile",
        (
            (
                0,
                Split(
                    "1.1",
                    "prev_move",
                    ((1, Leaf("1.1.1", "forward", 9, 8)), (3, Leaf("1.1.2", "back", 2, 1))),
                    Leaf("1.1.3", "forward", 4, 4),
                ),
            ),
            (2, Leaf("1.2", "back", 3, 3)),
        ),
        Leaf("1.3", "left", 1, 1),
    )
    aim = Split(
        "2",
        "angle",
        (("-", Leaf("2.1", "right")), ("+", Leaf("2.2", "left"))),
        Leaf("2.3", None),
    )
    find = Split(
        "4",
        "angle",
        (
            ("0", Split("4.1", "dist", (("far", Leaf("4.1.1", "forward")),), Leaf("4.1.2", None))),
            ("-", Leaf("4.2", "right")),
        ),
        Split(
            "4.3",
            "tactile",
            ((2, Leaf("4.3.1", "back")), (1, Leaf("4.3.2", None))),
            Leaf("4.3.3", "left"),
        ),
    )
    layers = (
        Layer(
            0,
            "drop",
            pat(lit("carried", EQ, 1), lit("dist", EQ, "near")),
            lit("delivered", EQ, 1),
            "d",
            action="drop",
        ),
        Layer(
            1,
            "approach",
            pat(lit("carried", EQ, 1), lit("angle", IN, "0")),
            lit("dist", EQ, "near"),
            "dist=near",
            tree=Tree("dist=near", approach),
        ),
        Layer(
            2, "aim", pat(lit("carried", NE, 0)), lit("angle", EQ, "0"), "angle=0", tree=Tree("angle=0", aim)
        ),
        Layer(3, "grab", pat(lit("tactile", EQ, 1)), lit("carried", EQ, 1), "carried=1", action="grab"),
        Layer(
            4,
            "find",
            pat(lit("seen", EQ, 1), lit("prev_move", ANY)),
            lit("tactile", IN, 1, 2),
            "tactile=1",
            tree=Tree("tactile=1", find),
        ),
        Layer(5, "search", pat(), lit("seen", EQ, 1), "seen=1", tree=Tree("seen=1", Leaf("5", "left"))),
    )
    predictions = {
        "forward|dist|far": ["far", "mid"],
        "forward|dist|mid": ["mid", "near"],
        "left|angle|+": ["+", "0"],
        "right|angle|-": ["-", "0"],
        "grab|carried|0": [1],
    }
    return Network(
        sensors,
        ("forward", "back", "left", "right", "grab", "drop"),
        pat(lit("delivered", EQ, 1)),
        layers,
        fallback="right",
        metadata={
            "spec": "rover",
            "spec_sha256": "ab" * 32,
            "transitions": 4321,
            "reflexc_version": "0.1.0",
            "restart_fraction": 0.25,
            "predictions": predictions,
            "notes": {"seeds": [1, 2, 3], "ratio": 0.5, "ok": True, "none": None},
        },
    )


def odd() -> Network:
    """Corners: a layer that never matches, repeated and missing branches, UNCHANGED, empty IN, no fallback."""
    sensors = (
        SensorIR(
            "level",
            ("low", "ok", "high"),
            Quantization("bins", thresholds=(-1.0, 1.0), labels=("low", "ok", "high")),
        ),
        SensorIR("mode", (0, 1, 2)),
    )
    repeated = Split(
        "1",
        "mode",
        (
            (0, Leaf("1.1", "up")),
            (0, Leaf("1.2", "down")),
            (1, Split("1.3", "level", (), Leaf("1.3.1", "down"))),
        ),
        Leaf("1.4", None),
    )
    layers = (
        Layer(0, "never", pat(), lit("mode", ANY), "mode=*", action="up"),
        Layer(1, "empty in", pat(lit("mode", IN)), lit("level", EQ, "ok"), "level=ok", action="up"),
        Layer(
            2,
            "level",
            pat(lit("mode", UNCHANGED), lit("level", NE, "high")),
            lit("level", EQ, "ok"),
            "level=ok",
            tree=Tree("level=ok", repeated),
        ),
        Layer(3, "calm", pat(lit("level", EQ, "high")), lit("mode", EQ, 2), "mode=2", action="down"),
    )
    return Network(
        sensors, ("up", "down"), pat(lit("level", EQ, "ok"), lit("mode", EQ, 2)), layers, fallback=None
    )


def deep(depth: int = 60) -> Network:
    """One tree `depth` tests deep: a chain of splits on bit sensors, too deep for nested if/elif."""
    sensors = tuple(SensorIR(f"b{i}", (0, 1)) for i in range(depth)) + (SensorIR("done", (0, 1)),)
    node: Split | Leaf = Leaf("end", "stop")
    for i in reversed(range(depth)):
        node = Split(f"n{i}", f"b{i}", ((1, node),), Leaf(f"n{i}.off", "left" if i % 2 else "right"))
    layers = (Layer(0, "chain", pat(), lit("done", EQ, 1), "done=1", tree=Tree("done=1", node)),)
    return Network(sensors, ("left", "right", "stop"), pat(lit("done", EQ, 1), lit("b0", EQ, 0)), layers)


def deep50() -> Network:
    """The deepest tree still written as nested if/elif."""
    return deep(50)


def wide() -> Network:
    """Discrete domains the fast path treats apart: negative values, gaps, ints CPython does not share."""
    sensors = (
        SensorIR("gear", (-5, -2, 0, 3)),  # small ints: the fast table, negatives at its end
        SensorIR("code", (-7, 0, 255, 256, 257, 1000)),  # not all small: the type and dict test
        SensorIR("tilt", ("-", "0", "+"), Quantization("sign", deadband=0.0)),
    )
    pick = Split(
        "1",
        "code",
        ((257, Leaf("1.1", "stop")), (-7, Leaf("1.2", "back"))),
        Split("1.3", "gear", ((-5, Leaf("1.3.1", "back")), (3, Leaf("1.3.2", None))), Leaf("1.3.3", "go")),
    )
    layers = (
        Layer(
            0, "level", pat(lit("gear", NE, -2)), lit("tilt", EQ, "0"), "tilt=0", tree=Tree("tilt=0", pick)
        ),
        Layer(1, "park", pat(), lit("code", EQ, 0), "code=0", action="stop"),
    )
    predictions = {"go|gear|-5": [-5, -2], "go|code|1000": [1000], "stop|tilt|+": ["+", "0", "-"]}
    return Network(
        sensors,
        ("go", "back", "stop"),
        pat(lit("code", EQ, 0), lit("tilt", EQ, "0")),
        layers,
        fallback="go",
        metadata={"predictions": predictions},
    )


NETWORKS = {"tiny": tiny, "rover": rover, "odd": odd, "deep": deep, "deep50": deep50, "wide": wide}
