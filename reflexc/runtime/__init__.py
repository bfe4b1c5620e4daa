"""The code that runs inside an emitted controller.py, as importable, tested Python.

Every module here imports nothing at all (no reflexc, no standard library, no `from __future__`):
reflexc.emit.python pastes each one's source, all but its module docstring, verbatim into every
controller.py it writes, and reflexc imports the same modules where it runs the same rules in
memory (the executor, the tree learner, the learning loop's check). So the two cannot drift
apart. Their helpers' names start with an underscore because in controller.py they are private
to the module. What they need, they take as parameters; none reads a constant of controller.py,
so each one runs and is tested on its own (tests/test_runtime.py).
"""
