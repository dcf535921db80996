"""A small valid support model for the model-file tests (``tests/support/test_model_file.py``,
``tests/test_hostile_inputs.py``, ``tests/test_fuzz_files.py``): Markov rows summing to 1, Eq 4.1
sums with ``num <= den``, an EM trace with NaN after an early stop, non-ASCII names and fit
settings of every JSON kind."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from hrcjax.hmm import BernoulliHMMParams
from hrcjax.support.model import SupportModel

__all__ = ["make_model"]


def make_model(K: int = 3, D: int = 4, B: int = 2, seed: int = 0) -> SupportModel:
    rng = np.random.default_rng(seed)
    f = np.float32
    trace = np.array([-10.5, -9.25, -9.0, np.nan, np.nan], f)  # NaN after an early stop
    return SupportModel(
        hmm=BernoulliHMMParams(jnp.asarray(rng.dirichlet(np.ones(K)), f),
                               jnp.asarray(rng.dirichlet(np.ones(K), K), f),
                               jnp.asarray(rng.random((K, D)), f)),
        preference_num=jnp.asarray(rng.random((K, B)), f),
        preference_den=jnp.asarray(rng.random(K) + 1, f),
        log_likelihood_trace=jnp.asarray(trace),
        feature_names=tuple(f"feature {i}" for i in range(D)),
        behaviour_names=tuple(f"bring part {j} – ü" for j in range(B)),
        task_name="chair (lab 2)", rule="threshold", threshold=0.35, dt=2, start_row=False,
        fit_settings=(("method", "em"), ("num_states", K), ("tol", None), ("key", (0, 42)),
                      ("transition_pseudocount", ((0.5, 0.0), (0.0, 0.5))), ("lr", 1e-3),
                      ("flag", True)),
        version="0.1.0")
