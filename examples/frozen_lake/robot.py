"""FrozenLake (Gymnasium's 4x4 map) as a reflexc robot: the whole adapter is the sensor function.

The lake's observation is the cell number; the robot reads it as a row and a column.
"""

import gymnasium

from reflexc.robots import Setting
from reflexc.robots.gym_robot import GymRobot


class Lake(GymRobot):
    NAME = "lake"
    SENSORS = ("row", "col")
    ACTIONS = ("left", "down", "right", "up")  # FrozenLake's action indices 0-3, in order
    SETTINGS = {
        "step_budget": Setting(30, "movements per problem before the next one is drawn"),
        "slippery": Setting(False, "the ice makes the walker slide sideways a third of the time"),
    }

    def make_env(self):
        return gymnasium.make("FrozenLake-v1", is_slippery=bool(self.settings["slippery"]))

    def sensors(self, observation, info):
        return {"row": int(observation) // 4, "col": int(observation) % 4}
