"""Runs of a robot: the learning loop, evaluation, baselines, curves and episode pictures.

The names here are the ones the command line offers before any robot is loaded.
"""

# How `reflexc learn` moves once it has knowledge (reflexc.runs.learn).
STRATEGIES = {
    "loop": "random movements until a complete chain exists, then by the knowledge with a share of random ones",
    "directed": "random among useful actions, the knowledge from the first compile, untried actions first",
}

# How the training of a learning curve moves (reflexc.runs.curve).
MODES = ("random", "learn")
