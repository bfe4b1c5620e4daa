"""A decision tree as tables: the walk to a leaf, and the tests that led there.

A controller writes most trees as nested if/elif; one too deep for that it walks with _walk(),
and explain() retraces every leaf with _path(). reflexc.plan.executor walks every tree with
both, on the tables reflexc.learn.trees.tree_tables() builds.
"""


def _walk(nodes, values):
    """The action at the leaf a tree's table `nodes` reaches for `values`, and the leaf's position.

    A split is (the position in `values` of the value it tests, {value: child position}, default
    child position), a leaf (None, action); position 0 is the root.
    """
    position = 0
    node = nodes[0]
    while node[0] is not None:
        position = node[1].get(values[node[0]], node[2])
        node = nodes[position]
    return node[1], position


def _path(nodes, leaf, names, state):
    """The tests taken from the root to position `leaf` of a tree: "sensor=value" each,
    " (default)" added where no branch names the value, then "leaf <node id>".

    `nodes` holds per position (node id, parent position, None at the root, else (the position
    in `state` and `names` of the sensor the parent tests, whether this is its default branch)).
    """
    node, parent, test = nodes[leaf]
    path = [f"leaf {node}"]
    while test is not None:
        sensor, default = test
        path.append(f"{names[sensor]}={state[sensor]}{' (default)' if default else ''}")
        _, parent, test = nodes[parent]
    path.reverse()
    return path
