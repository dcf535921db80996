"""The personalised supportive-behaviour model of thesis Chapter 4 and how it is scored.

* :mod:`hrcjax.support.preference_model` -- P(U_j | H = k) from the smoothed posteriors of a few
  labelled trajectories (Eq 4.1), also as sufficient statistics that grow with every labelled
  recording, and the predicted behaviour probabilities (Eqs 4.2-4.4).
* :mod:`hrcjax.support.model` -- a fitted model from a user's own recordings
  (:class:`~hrcjax.support.model.SupportModel`: HMM, Eq 4.1 sums, names, rule, ``dt``, fit
  settings; Secs 4.1.3-4.1.4): ``fit_model``, ``add_labelled``, ``model_predictions``.
* :mod:`hrcjax.support.fit_inputs` -- the argument checks of ``fit_model`` and
  ``add_labelled`` (names, decision rule, labels, the start row, the recorded fit settings).
* :mod:`hrcjax.support.online` -- the pure, jitted step API of a robot loop: ``init_belief``,
  ``update`` (one normalised forward step), ``predict`` (Eqs 4.2-4.4), ``decide``, ``step``.
* :mod:`hrcjax.support.kernels` -- the unvalidated kernels both the online API and
  ``model_predictions`` run (the prepared ``OnlineModel``, one filtering step, the ``dt``-step
  prediction, the decision rule, their scans over whole recordings).
* :mod:`hrcjax.support.fitting` -- ``fit_from_recordings`` / ``score_recordings``: a model fitted
  on, and scored against, recordings and labels as :mod:`hrcjax.io` reads them (what
  ``hrcjax fit`` and ``hrcjax score`` run).
* :mod:`hrcjax.support.model_file` -- ``save_model`` / ``load_model``: one versioned NPZ + JSON
  file per model (``docs/model_file.md``).
* :mod:`hrcjax.support.decisions` -- the decision rules of Secs 4.1 (single most probable
  behaviour) and 4.2 (every behaviour above 0.5); strict / parallel-tolerant / lenient error
  counts.
* :mod:`hrcjax.support.labelled` -- ``select_labelled``: which recordings to label, chosen
  without labels (random, or a greedy cover of the observed contexts; Sec 4.2's "decided-upon
  set of trajectories ... chosen to cover different trajectories").
* :mod:`hrcjax.support.baseline` -- the knowledge-informed random agent of Sec 4.2.
* :mod:`hrcjax.support.calibrated` -- the exact (Bayes) next-step probabilities of a small task
  and the errors of that perfectly calibrated predictor, the reference beside the Ch 4 figures.

The HMM that supplies the posteriors is :mod:`hrcjax.hmm`; the preference *sets* (what a user
wants) are :mod:`hrcjax.tasks.preference_sets`.
"""

from hrcjax.support import (
    baseline,
    calibrated,
    decisions,
    fit_inputs,
    fitting,
    kernels,
    labelled,
    model,
    model_file,
    online,
    preference_model,
)
from hrcjax.support.fitting import fit_from_recordings, score_recordings
from hrcjax.support.labelled import select_labelled
from hrcjax.support.model import SupportModel, add_labelled, fit_model, model_predictions
from hrcjax.support.model_file import MODEL_FORMAT_VERSION, load_model, save_model
from hrcjax.support.preference_model import (
    fit_preferences,
    label_mask,
    predict_behaviours,
    preference_statistics,
    preferences_from_statistics,
)

__all__ = [
    "MODEL_FORMAT_VERSION",
    "SupportModel",
    "add_labelled",
    "baseline",
    "calibrated",
    "decisions",
    "fit_model",
    "fit_from_recordings",
    "fit_inputs",
    "fit_preferences",
    "fitting",
    "kernels",
    "label_mask",
    "labelled",
    "load_model",
    "model",
    "model_file",
    "model_predictions",
    "online",
    "predict_behaviours",
    "preference_model",
    "preference_statistics",
    "score_recordings",
    "select_labelled",
    "preferences_from_statistics",
    "save_model",
]
