"""A robot of your own, in the fewest lines: a cart in a corridor with a door.

The cart starts somewhere before the door; it must push the door open, then drive through
to the far end. Driving into the closed door does nothing. reflexc repeats `step` until a
quantized reading changes, so `forward` runs until the cart reaches the next stretch.
"""

import random

from reflexc.robots import Setting, StepRobot

LENGTH = 10.0  # m
DOOR = 7.0  # the door's position, m


class Corridor(StepRobot):
    NAME = "corridor"
    SENSORS = ("position", "door_open", "last")
    ACTIONS = ("forward", "back", "push")
    SETTINGS = {
        "speed": Setting(0.25, "how far one step drives the cart, m"),
        "step_budget": Setting(60, "movements per problem before the next one is drawn"),
    }
    FAULTS = {"reversed": "forward and back are wired the wrong way round"}

    def new_problem(self, seed):
        rng = random.Random(seed)
        return {"start": rng.uniform(0.0, DOOR - 1.0), "door_open": rng.random() < 0.2}

    def start(self, problem):
        self.x = problem["start"]
        self.door = 1 if problem["door_open"] else 0
        self.last = 0
        return self.readings()

    def step(self, action):
        speed = float(self.settings["speed"])
        if self.fault == "reversed" and action in ("forward", "back"):
            action = "back" if action == "forward" else "forward"
        if action == "forward":
            limit = LENGTH if self.door else DOOR - 0.1
            self.x = min(self.x + speed, limit)
        elif action == "back":
            self.x = max(self.x - speed, 0.0)
        elif abs(self.x - DOOR) < 0.5:
            self.door = 1
        self.last = self.ACTIONS.index(action) + 1
        return self.readings()

    def readings(self):
        return {"position": self.x, "door_open": self.door, "last": self.last}

    def reference(self):
        def policy(readings):
            if readings["position"] >= LENGTH - 0.5:
                return None
            if not readings["door_open"] and readings["position"] >= DOOR - 0.5:
                return "push"
            return "forward"

        return policy
