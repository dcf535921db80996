"""HMAB-RL options derived from a task's HTM (each sequential sub-task an option): against
Tables 5.4-5.5 on the chair (the tables' text, typed here), by hand on tiny tasks, end to end
on an own task file through the gymnax adapter, and the refusals that say what to pass."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax.rl.builder import build_env
from hrcjax.rl.configs import algorithm_config, make_env
from hrcjax.rl.options import OptionSet, chair_options, default_options, derive_options
from hrcjax.tasks import get_preferences, get_task
from hrcjax.tasks.htm import Leaf, Parallel, Sequential, Task, save_task
from hrcjax.tasks.preference_sets import JointPreferenceSet, PreferenceSet, save_preferences

NONE = "no action"
# Table 5.4 (robot) and Table 5.5 (human), the Policy column, in the tables' order
TABLE_5_4 = [("bring dowel", NONE, "bring back bracket"), ("bring dowel", "bring back bracket"),
             ("bring seat", "hold"), ("bring long dowel", NONE)]
TABLE_5_5 = [(NONE, "bring screwdriver", NONE), (NONE, NONE), ("bring back", NONE)]

TINY = Task("tiny", Sequential((Leaf("a"), Leaf("b"))))
TINY_PREFS = JointPreferenceSet("tiny", ("x", "y", NONE), ("u", NONE),
                                {"a": (("x", "u"), ("y", NONE)), "b": (("x", "u"),)})


def test_derived_chair_options_are_tables_5_4_and_5_5():
    task, prefs = get_task("chair"), get_preferences("joint")
    derived = derive_options(task, prefs)
    assert [p for _, p in derived.robot] == TABLE_5_4
    assert [p for _, p in derived.human] == TABLE_5_5
    assert default_options(task, prefs) == chair_options()  # with the thesis's names
    # ... and the option tables the environment is built with are the same
    a = build_env(task, prefs, options=derived, observation="state")
    b = build_env(task, prefs, options=chair_options(), observation="state")
    for name in ("opt_valid", "opt_next", "opt_final", "opt_hw_cdf", "opt_len", "opt_pairs"):
        np.testing.assert_array_equal(getattr(a.tables, name), getattr(b.tables, name), name)
    assert make_env(algorithm_config("hmab")).robot_options == tuple(
        n for n, _ in chair_options().robot)


def test_derived_options_of_tiny_tasks_by_hand():
    got = derive_options(TINY, TINY_PREFS)
    assert got == OptionSet(robot=(("a + b", ("x", "y", "x")), ("a", ("x", "y"))),
                            human=(("a + b", ("u", NONE, "u")), ("a", ("u", NONE))))
    # nested: (p -> q) || r with r two steps; p, q one step each; a lone one-step leaf s
    task = Task("nest", Parallel((Sequential((Leaf("p"), Leaf("q"))), Leaf("r"), Leaf("s"))))
    prefs = JointPreferenceSet("nest", ("x", "y", NONE), ("u", NONE),
                               {"p": (("x", "u"),), "q": (("y", NONE),),
                                "r": (("y", "u"), ("y", "u")), "s": (("x", NONE),)})
    got = derive_options(task, prefs)
    assert got.robot == (("p + q", ("x", "y")), ("r", ("y", "y")))
    assert got.human == (("p + q", ("u", NONE)), ("r", ("u", "u")))


def test_hmab_on_an_own_task_file_works_end_to_end(tmp_path):
    gymnax_env = pytest.importorskip("hrcjax.rl.gymnax_env")
    task_path, prefs_path = tmp_path / "tiny.yaml", tmp_path / "tiny_pairs.json"
    save_task(TINY, task_path)
    save_preferences(TINY_PREFS, prefs_path)
    genv, p = gymnax_env.make_gymnax_env("hmab", task_path, prefs_path)
    R = genv.env.R
    assert genv.env.robot_options == ("a + b", "a") and genv.num_actions == R + 2

    @jax.jit
    def from_start(a):
        _, st = genv.reset(jax.random.key(0), p)
        _, st2, r, term, _, info = genv.step(jax.random.key(1), st, a, p)
        return r, term, info["s_next"], info["primitive_steps"]

    # option "a + b": the whole task in one decision epoch of 3 primitive steps, reward 20
    r, term, _, n = from_start(jnp.int32(R))
    assert (float(r), bool(term), int(n)) == (20.0, True, 3)
    # option "a": valid, not final: 5, two primitive steps, state "a done" (index 2)
    r, term, s_next, n = from_start(jnp.int32(R + 1))
    assert (float(r), bool(term), int(s_next), int(n)) == (5.0, False, 2, 2)


def test_hmab_without_derivable_options_refuses_saying_what_to_pass():
    cfg = algorithm_config("hmab")
    labels = PreferenceSet("labels", ("x", NONE), {"a": ("x",), "b": ("x",)}, no_action=NONE)
    with pytest.raises(ValueError, match=r"label set: pass options=OptionSet"):
        make_env(cfg, TINY, labels)
    flat = Task("flat", Parallel((Leaf("a"), Leaf("b"))))
    one_step = JointPreferenceSet("one", ("x", NONE), ("u", NONE),
                                  {"a": (("x", "u"),), "b": (("x", NONE),)})
    with pytest.raises(ValueError, match=r"no sequential sub-task of two or more steps.*"
                                         r"pass options=OptionSet"):
        make_env(cfg, flat, one_step)
    # an explicit option set is used as given
    opts = OptionSet(robot=(("xx", ("x", "x")),), human=(("uu", ("u", NONE)),))
    assert make_env(cfg, flat, one_step, options=opts).robot_options == ("xx",)
