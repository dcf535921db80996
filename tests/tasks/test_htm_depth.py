"""Deeply nested task trees and task files give an HTMError naming the place, not RecursionError."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from hrcjax.tasks.htm import (
    MAX_DEPTH,
    HTMError,
    Leaf,
    Parallel,
    Sequential,
    Task,
    count_trajectories,
    enabled_leaves,
    load_task,
    sample_trajectories,
    save_task,
)


def _chain_text(levels: int) -> str:
    """JSON of a chain of ``levels`` nodes: sequential nodes around one leaf (built as text, so
    that writing it needs no recursion either)."""
    text = '{"kind": "leaf", "name": "a"}'
    for _ in range(levels - 1):
        text = '{"kind": "sequential", "children": [' + text + "]}"
    return '{"name": "deep", "root": ' + text + "}"


@pytest.mark.parametrize("suffix", [".json", ".yaml"])
def test_file_5000_levels_deep_names_the_place(tmp_path, suffix):
    path = tmp_path / f"deep{suffix}"
    path.write_text(_chain_text(5000))  # JSON is valid YAML (flow style)
    with pytest.raises(HTMError) as e:
        load_task(path)
    msg = str(e.value)
    assert str(path) in msg
    assert f"nested more than {MAX_DEPTH} levels deep" in msg
    assert "root/children[0]/children[0]" in msg  # the path into the tree, elided in the middle
    assert "line 1, column" in msg
    assert not isinstance(e.value.__cause__, RecursionError)


def test_file_that_parses_but_is_too_deep_names_the_tree_path(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text(_chain_text(MAX_DEPTH + 1))
    with pytest.raises(HTMError, match=f"nested more than {MAX_DEPTH} levels") as e:
        load_task(path)
    assert "root/sequential[0]/sequential[0]/" in str(e.value)


def test_deep_metadata_is_refused_too(tmp_path):
    path = tmp_path / "meta.json"
    path.write_text('{"name": "m", "root": {"kind": "leaf", "name": "a"}, "metadata": {"x": '
                    + "[" * 5000 + "]" * 5000 + "}}")
    with pytest.raises(HTMError, match="file is nested more than") as e:
        load_task(path)
    assert "metadata/x[0][0]" in str(e.value)


def test_tree_built_in_python_5000_levels_deep():
    root = Leaf("a")
    for _ in range(4999):
        root = Sequential((root,))
    with pytest.raises(HTMError, match=f"more than {MAX_DEPTH} levels deep, at root/sequential"):
        Task("deep", root)


def _deepest_allowed() -> Task:
    """MAX_DEPTH levels: a chain of one-child sequential nodes with three parallel nodes
    Parallel(leaf x_i, rest of the chain) on the way (i = 1, 34, 67); the last level is a leaf."""
    node = Leaf("bottom")
    for i in range(MAX_DEPTH - 1, 0, -1):
        node = Parallel((Leaf(f"x{i}"), node)) if i % 33 == 1 else Sequential((node,))
    return Task("deepest", node)


def test_deepest_allowed_tree_works_everywhere(tmp_path):
    task = _deepest_allowed()
    assert task.leaf_names == ("x1", "x34", "x67", "bottom")
    # By hand: at each parallel node x_i runs before or after everything below it.
    valid = {("bottom",)}
    for x in ("x67", "x34", "x1"):
        valid = {(x, *t) for t in valid} | {(*t, x) for t in valid}
    assert count_trajectories(task) == len(valid) == 8
    for suffix in (".json", ".yaml"):
        save_task(task, tmp_path / f"t{suffix}")
        assert load_task(tmp_path / f"t{suffix}") == task
    assert enabled_leaves(task, []) == {"x1", "x34", "x67", "bottom"}
    assert enabled_leaves(task, ["bottom", "x67"]) == {"x34"}
    leaves, mask = sample_trajectories(jax.random.key(0), task, 16)
    assert np.asarray(mask).all()
    names = {tuple(task.leaf_names[i] for i in row) for row in np.asarray(leaves).tolist()}
    assert names <= valid and len(names) > 1
