"""The two readings of object presence (Sec 4.2; :func:`compile_objects`'s ``reading``) against
feature rows written out by hand for one trajectory of the Fig 4.11 chair, the look-alike rows
of the cumulative reading, and the object model's file round trip."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.tasks import get_task
from hrcjax.tasks.observations import (
    ObjectModel,
    compile_objects,
    object_feature_names,
    object_model,
    object_observations,
)

# Back block first, then the legs in the order 1, 3, 2, 4, then the seat.
TRAJ = ["gather parts back left", "gather parts back right", "gather parts back top",
        "assemble back", "gather parts leg 1", "gather parts leg 3", "gather parts leg 2",
        "gather parts leg 4", "gather parts seat", "assemble seat"]

BACK = ["top bracket >0", "top bracket >1", "long dowel >0", "back >0"]
ALL_LEGS = ["front bracket >0", "front bracket >1", "back bracket >0", "back bracket >1"]


def dowels(n):
    return [f"dowel >{k}" for k in range(n)]


# Rows 1..10 (row 0 is all zero), by the names of the features that are 1.
CUMULATIVE = [
    dowels(1) + ["top bracket >0"],
    dowels(2) + ["top bracket >0", "top bracket >1"],
    dowels(2) + BACK,
    dowels(2) + BACK + ["hold active"],
    dowels(3) + BACK + ["front bracket >0", "front bracket brought now"],
    dowels(4) + BACK + ["front bracket >0", "back bracket >0", "back bracket brought now"],
    dowels(5) + BACK + ["front bracket >0", "front bracket >1", "back bracket >0",
                        "front bracket brought now"],
    dowels(6) + BACK + ALL_LEGS + ["back bracket brought now"],
    dowels(6) + BACK + ALL_LEGS + ["seat >0"],
    dowels(6) + BACK + ALL_LEGS + ["seat >0", "hold active"],
]
# Block reading: the back's objects leave after "assemble back"; counts restart for the legs.
BLOCK = CUMULATIVE[:4] + [
    dowels(1) + ["front bracket >0", "front bracket brought now"],
    dowels(2) + ["front bracket >0", "back bracket >0", "back bracket brought now"],
    dowels(3) + ["front bracket >0", "front bracket >1", "back bracket >0",
                 "front bracket brought now"],
    dowels(4) + ALL_LEGS + ["back bracket brought now"],
    dowels(4) + ALL_LEGS + ["seat >0"],
    dowels(4) + ALL_LEGS + ["seat >0", "hold active"],
]


def _rows(names_per_row, feature_names):
    out = np.zeros((len(names_per_row) + 1, len(feature_names)))
    for t, names in enumerate(names_per_row, start=1):
        for n in names:
            out[t, feature_names.index(n)] = 1.0
    return out


def _observe(reading, traj=TRAJ):
    task = get_task("chair")
    arrays = compile_objects(object_model(task), task, reading)
    leaves = jnp.asarray([[task.leaf_index(n) for n in traj]])
    return np.asarray(object_observations(arrays, leaves, jnp.ones_like(leaves, bool)))[0]


@pytest.mark.parametrize("reading, expected", [("cumulative", CUMULATIVE), ("block", BLOCK)])
def test_reading_against_hand_written_rows(reading, expected):
    names = object_feature_names(object_model(get_task("chair")))
    assert len(names) == 19
    np.testing.assert_array_equal(_observe(reading), _rows(expected, names))


def test_default_reading_is_cumulative():
    task = get_task("chair")
    a = compile_objects(object_model(task), task)
    leaves = jnp.asarray([[task.leaf_index(n) for n in TRAJ]])
    np.testing.assert_array_equal(
        np.asarray(object_observations(a, leaves, jnp.ones_like(leaves, bool)))[0],
        _observe("cumulative"))


def test_look_alike_rows_of_the_cumulative_reading():
    legs_first = ["gather parts leg 1", "gather parts leg 2", "gather parts leg 3",
                  "gather parts leg 4", "gather parts seat", "assemble seat",
                  "gather parts back left", "gather parts back right", "gather parts back top",
                  "assemble back"]
    a, b = _observe("cumulative"), _observe("cumulative", legs_first)
    # "gather parts seat" (back first, row 9) == "gather parts back top" (legs first, row 9)
    np.testing.assert_array_equal(a[9], b[9])
    # The block reading tells them apart (seat block vs back block objects) ...
    assert not np.array_equal(_observe("block")[9], _observe("block", legs_first)[9])
    # ... but forgets the order: "gather parts back top" reads the same before (row 3) and
    # after (row 9) the legs, which the cumulative reading (Ch 5) distinguishes.
    np.testing.assert_array_equal(_observe("block")[3], _observe("block", legs_first)[9])
    assert not np.array_equal(a[3], b[9])


def test_block_reading_needs_the_data_and_round_trips():
    task = get_task("chair")
    model = object_model(task)
    assert ObjectModel.from_dict(model.to_dict()) == model
    bare = ObjectModel(model.inventory, model.needs, model.hold, model.step_flags)
    assert "leaves_workspace" not in bare.to_dict()
    with pytest.raises(ValueError, match="leaves_workspace"):
        compile_objects(bare, task, "block")
    with pytest.raises(ValueError, match="reading"):
        compile_objects(model, task, "sometimes")
    with pytest.raises(ValueError, match="unknown object"):
        ObjectModel(model.inventory, model.needs, leaves_workspace={"assemble seat": {"x": 1}})
