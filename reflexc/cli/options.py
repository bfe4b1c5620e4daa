"""Options several commands share."""

from __future__ import annotations

import argparse


def add_robot_options(p: argparse.ArgumentParser, fault: bool = True) -> None:
    """--robot, which overrides the spec's robot, and --fault, one of the robot's own faults."""
    p.add_argument(
        "--robot",
        metavar="ROBOT",
        help="the robot to run instead of the spec's `simulator`: a registered name "
        "(rover, gripper, thermostat, courier, or one a package adds), FILE.py:Class or module:Class",
    )
    if fault:
        p.add_argument(
            "--fault",
            metavar="NAME",
            help="give the robot one of its faults (`reflexc check SPEC` lists them; "
            "the rover's: swap_turns, dead_touch, slow_motors, big_obstacles)",
        )
