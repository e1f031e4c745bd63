"""`pipeline.sim.copies`: the fast deep copy builds what `copy.deepcopy` builds."""

import copy

import numpy as np

from pipeline.sim.copies import copy_instance


class Plain:
    pass


def test_copy_instance_is_a_deep_copy_that_keeps_aliasing():
    shared = {"a": [1, 2], "b": 3.0}
    obj = Plain()
    obj.name, obj.count, obj.speed, obj.lane = "x", 3, np.float64(2.5), ("a", "b", 1)
    obj.position = np.array([1.0, 2.0])
    obj.first, obj.second = shared, shared  # one dict, referenced twice
    obj.nested = (1, [2, 3])  # a tuple holding a mutable list
    twin = copy_instance(obj, {})
    assert type(twin) is Plain and vars(twin).keys() == vars(obj).keys()
    assert twin.name == "x" and twin.count == 3 and twin.speed == 2.5 and twin.lane == ("a", "b", 1)
    np.testing.assert_array_equal(twin.position, obj.position)
    assert twin.position is not obj.position  # mutables are copied ...
    assert twin.first is not shared and twin.first == shared and twin.first["a"] is not shared["a"]
    assert twin.first is twin.second  # ... and what was shared stays shared, like copy.deepcopy
    assert twin.nested == (1, [2, 3]) and twin.nested[1] is not obj.nested[1]
    reference = copy.deepcopy(obj)
    assert vars(reference).keys() == vars(twin).keys() and reference.first is reference.second


def test_a_memo_entry_is_reused():
    # what the env's copy seeds the memo with (the lanes, the spaces) is shared, not copied
    lane = [1.0]
    obj = Plain()
    obj.lane = lane
    twin = copy_instance(obj, {id(lane): lane})
    assert twin.lane is lane
