"""The bundled rover simulator: a pymunk world, its sensors and actions, and the rover's path planner."""

from reflexc.sim.planner import Obstacle, Plan, Planner
from reflexc.sim.rover import ACTIONS, FAULTS, SETTINGS, MapMark, RoverSim, StepResult, contact_code
from reflexc.sim.world import Problem, generate_problem, hardness, measure_hardness, solvable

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
