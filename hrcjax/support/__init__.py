"""The personalised supportive-behaviour model of thesis Chapter 4 and how it is scored.

* :mod:`hrcjax.support.preference_model` -- P(U_j | H = k) from the smoothed posteriors of a few
  labelled trajectories (Eq 4.1) and the predicted behaviour probabilities (Eqs 4.2-4.4).
* :mod:`hrcjax.support.decisions` -- the decision rules of Secs 4.1 (single most probable
  behaviour) and 4.2 (every behaviour above 0.5); strict / parallel-tolerant / lenient error
  counts.
* :mod:`hrcjax.support.baseline` -- the knowledge-informed random agent of Sec 4.2.
* :mod:`hrcjax.support.calibrated` -- the exact (Bayes) next-step probabilities of a small task
  and the errors of that perfectly calibrated predictor, the reference beside the Ch 4 figures.

The HMM that supplies the posteriors is :mod:`hrcjax.hmm`; the preference *sets* (what a user
wants) are :mod:`hrcjax.tasks.preference_sets`.
"""

from hrcjax.support import baseline, calibrated, decisions, preference_model
from hrcjax.support.preference_model import fit_preferences, label_mask, predict_behaviours

__all__ = [
    "baseline",
    "calibrated",
    "decisions", "fit_preferences", "label_mask", "predict_behaviours", "preference_model"]
