"""The bundled rover simulator: a pymunk world, its sensors and actions, and the rover's path planner.

It needs the extra `sim` (pymunk, numpy); without it, importing this package says so in one line.
"""

from reflexc.errors import need_extra

need_extra("sim", "the bundled rover simulator", "pymunk", "numpy")

# These imports follow the check on purpose: without the extra they would fail with a traceback.

from reflexc.robots.rover.planner import Obstacle, Plan, Planner  # noqa: E402
from reflexc.robots.rover.rover import ACTIONS, FAULTS, SETTINGS, MapMark, RoverSim, StepResult, contact_code  # noqa: E402
from reflexc.robots.rover.world import Problem, generate_problem, hardness, measure_hardness, solvable  # noqa: E402

__all__ = [
    "ACTIONS",
    "FAULTS",
    "SETTINGS",
    "MapMark",
    "Obstacle",
    "Plan",
    "Planner",
    "Problem",
    "RoverSim",
    "StepResult",
    "contact_code",
    "generate_problem",
    "hardness",
    "measure_hardness",
    "solvable",
]
