"""The Chapter 4 fit stage with the runs mapped (``fit_runs="map"``, ``lax.map``) or vmapped
(the default): each run must be the EM fit of that run's data alone
(:func:`hrcjax.hmm.fit_em`, called directly), a mapped run must not depend on the runs that
share its call, and a sweep must give the same errors either way."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from hrcjax import hmm
from hrcjax.experiments import ch4
from hrcjax.experiments.ch4 import engine
from hrcjax.experiments.ch4.config import stage_config

_K, _PADDED = 5, 8
# The data-driven start: the rounding bound below was measured for it (hmmlearn's uniform
# start moves the batched and unbatched log-likelihoods apart by about 2e-5 relative).
_CFG = dataclasses.replace(ch4.apply_profile(ch4.quick_config(ch4.EXPERIMENTS["fig4_12"]),
                                             "data-start"),
                           num_train=24, em_iters=6, runs=3, states=(_K,))


@pytest.fixture(scope="module")
def stage_inputs():
    keys = jax.random.split(jax.random.key(3), _CFG.runs)
    data = engine.run_data(_CFG, keys)
    return keys, data["train_obs"], data["train_mask"], jnp.asarray(_K, jnp.int32)


def _fit(mapped: bool):
    return engine.compiled_fit(stage_config(_CFG, ch4.FIT_FIELDS), _PADDED, mapped)


@pytest.mark.parametrize("mapped", [False, True])
def test_each_run_is_the_direct_fit_of_its_data(stage_inputs, mapped):
    keys, obs, mask, k = stage_inputs
    params, log_lik = _fit(mapped)(*stage_inputs)
    for r in range(_CFG.runs):
        # the stage's key use, written out: the fit key is the third of six from the run key
        direct = hmm.fit_em(jax.random.split(keys[r], 6)[2], obs[r], mask[r], _K,
                            num_iters=_CFG.em_iters, tol=_CFG.em_tol,
                            tol_scale=_CFG.em_tol_scale, num_restarts=_CFG.restarts,
                            padded_states=_PADDED, init=_CFG.init,
                            initial_pseudocount=_CFG.em_pseudocounts[0],
                            transition_pseudocount=_CFG.em_pseudocounts[1],
                            emission_pseudocount=_CFG.em_pseudocounts[2])
        # Six EM updates on noise-free object features amplify the float rounding of the
        # batched vs unbatched products (up to about 3e-5 in a probability on 2 CPU cores); a
        # wrong key or wrong data would differ by far more than 1e-4.
        for got, ref in zip(jax.tree.leaves(params), jax.tree.leaves(direct.params),
                            strict=True):
            np.testing.assert_allclose(np.asarray(got[r]), np.asarray(ref), rtol=0, atol=1e-4)
        np.testing.assert_allclose(float(log_lik[r]),
                                   float(direct.final_objective[direct.best_restart]),
                                   rtol=1e-5)


def test_a_mapped_run_does_not_depend_on_the_runs_beside_it(stage_inputs):
    keys, obs, mask, k = stage_inputs
    fit = _fit(True)
    together = fit(keys, obs, mask, k)
    for r in range(_CFG.runs):
        alone = fit(keys[r:r + 1], obs[r:r + 1], mask[r:r + 1], k)
        for a, b in zip(jax.tree.leaves(together), jax.tree.leaves(alone), strict=True):
            assert np.array_equal(np.asarray(a[r]), np.asarray(b[0]))


def test_a_sweep_gives_the_same_errors_mapped_or_vmapped():
    keys = jax.random.split(jax.random.key(4), _CFG.runs)
    batched = ch4.sweep_states(_CFG, _K, keys, buckets=(_PADDED,))
    mapped = ch4.sweep_states(_CFG, _K, keys, buckets=(_PADDED,), fit_runs="map")
    np.testing.assert_array_equal(mapped["errors"], batched["errors"])
    np.testing.assert_array_equal(mapped["errors_lenient"], batched["errors_lenient"])
    # float32 sums over every test step of parameters that agree to float rounding
    np.testing.assert_allclose(mapped["log_likelihood"], batched["log_likelihood"], rtol=1e-4)


def test_sweep_refuses_an_unknown_fit_runs():
    with pytest.raises(ValueError, match="fit_runs"):
        ch4.sweep(_CFG, fit_runs="pmap", show_progress=False)
