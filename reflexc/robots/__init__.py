"""Robots reflexc drives: the robot interface, the registry that finds a spec's robot, and the
bundled robots (the pymunk rover and three plain-Python ones)."""

from reflexc.robots.interface import (
    CHANGED,
    ENDINGS,
    GOAL,
    INTERFACE_VERSION,
    TIME,
    Movement,
    Robot,
    Setting,
    StepRobot,
    goal_test,
    quantized_change,
)

__all__ = [
    "CHANGED",
    "ENDINGS",
    "GOAL",
    "INTERFACE_VERSION",
    "TIME",
    "Movement",
    "Robot",
    "Setting",
    "StepRobot",
    "goal_test",
    "quantized_change",
]
