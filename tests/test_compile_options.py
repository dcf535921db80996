"""The compile options of brief programs (``hrcjax.compile_options``) change how XLA
compiles, not what the programs compute: each program that uses them gives the same bits as
with XLA's defaults. (The Chapter 5 learners' small-sweep program is checked in
``tests/rl/test_rl_compile.py``. Appendix A's programs do not use them: with the elemental
emitters some of its extrapolation errors move by one float32 ulp.)"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from hrcjax.compile_options import LEGACY_EMITTERS, XLA_CPU_DEFAULTS, brief_program
from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import engine


def test_brief_program_options():
    assert LEGACY_EMITTERS == {"xla_cpu_use_fusion_emitters": False}
    assert brief_program() == {"xla_cpu_use_fusion_emitters": False}
    assert brief_program(level=0) == {"xla_cpu_use_fusion_emitters": False,
                                      "xla_backend_optimization_level": 0}
    with pytest.raises(ValueError, match="level must be"):
        brief_program(level=4)
    # XLA knows the option: a program compiles with it (an unknown name is an error there).
    f = jax.jit(lambda x: x * 2.0 + 1.0, compiler_options=brief_program(level=1))
    assert float(f(np.float32(3.0))) == 7.0
    with pytest.raises(Exception, match="No such compile option"):
        jax.jit(lambda x: x + 1.0, compiler_options={"xla_cpu_no_such_option": True})(1.0)


def _ch4_stages(cfg: ch4.Ch4Config, keys: jax.Array) -> list[np.ndarray]:
    for f in (engine.compiled_train_data, engine.compiled_test_data, engine.compiled_score):
        f.cache_clear()  # the fit stage's options are not changed: its program is reused
    out = ch4.sweep_group_states([cfg], 4, keys)
    return [np.asarray(x) for x in jax.tree.leaves(out)]


def test_ch4_data_and_score_stages_give_the_default_bits(monkeypatch):
    # Fig 4.12's setting (object features, both decision counts): every data-stage branch.
    cfg = dataclasses.replace(ch4.EXPERIMENTS["fig4_12"], num_train=12, label_counts=(2,),
                              states=(4,), runs=2, num_test=2, em_iters=3)
    keys = jax.random.split(jax.random.key(5), 2)
    brief = _ch4_stages(cfg, keys)
    assert engine.DATA_COMPILER_OPTIONS["xla_cpu_use_fusion_emitters"] is False
    assert engine.SCORE_COMPILER_OPTIONS["xla_cpu_use_fusion_emitters"] is False
    for name in ("DATA_COMPILER_OPTIONS", "SCORE_COMPILER_OPTIONS"):
        monkeypatch.setattr(engine, name, dict(XLA_CPU_DEFAULTS))  # whatever XLA_FLAGS says
    default = _ch4_stages(cfg, keys)
    monkeypatch.undo()
    for f in (engine.compiled_train_data, engine.compiled_test_data, engine.compiled_score):
        f.cache_clear()
    assert len(brief) == len(default) and len(brief) > 0
    for a, b in zip(brief, default, strict=True):
        assert a.dtype == b.dtype
        np.testing.assert_array_equal(a, b)
