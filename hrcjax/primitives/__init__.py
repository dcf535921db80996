"""Motion primitives and granularity discovery (thesis Chapter 3, Framework 1).

* :mod:`hrcjax.primitives.mocap` -- the seeded motion-capture simulator of the partial IKEA-chair
  assembly (Secs 3.3-3.4.1; the thesis's recordings are not public) with ground-truth labels at
  three granularity levels, and NPZ files for users' own recordings.
* :mod:`hrcjax.primitives.dtw` -- dynamic time warping distance matrices (banded, tiled, jitted).
* :mod:`hrcjax.primitives.knn` -- k-nearest-neighbour classification with DTW (Sec 3.4.3).
* :mod:`hrcjax.primitives.metrics` -- confusion matrix, precision, recall, F1 (Table 3.2).
* :mod:`hrcjax.primitives.granularity` -- Framework 1 automated: learned primitives (the Gaussian
  HMM of :mod:`hrcjax.hmm.gaussian`) -> windows -> DTW k-NN -> the granularity level, and the
  participant classification.
"""

from hrcjax.primitives import dtw, knn, metrics, mocap, granularity  # noqa: I001  (dependency order)

__all__ = ["dtw", "granularity", "knn", "metrics", "mocap"]
