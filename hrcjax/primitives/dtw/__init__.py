"""Dynamic time warping (DTW) distance matrices in pure JAX.

The thesis (Sec 3.4.3) classifies windows of learned-primitive time series with k-NN and DTW.
This package computes the full test x train DTW distance matrix in one jitted call:

* ``x`` of shape ``(M, L1)`` or ``(M, L1, C)`` (test) against ``y`` of shape ``(N, L2)`` or
  ``(N, L2, C)`` (train), lengths and channel count static; the result has shape ``(M, N)``.
* **Recurrence.** ``D[-1, -1] = 0``, ``D[i, -1] = D[-1, j] = inf`` and
  ``D[i, j] = c(x_i, y_j) + min(D[i-1, j], D[i, j-1], D[i-1, j-1])``.
* **Local cost** ``cost="squared"`` (default): ``c = sum_ch (x_i - y_j)**2`` and the returned
  distance is ``sqrt(D[L1-1, L2-1])``. This is exactly what tslearn ``cdist_dtw`` and
  dtaidistance ``distance_matrix_fast`` (default ``inner_dist="squared euclidean"``, also
  ``dtw_ndim``) return: the square root of the summed squares along the optimal path.
  ``cost="abs"``: ``c = sum_ch |x_i - y_j|`` and the distance is ``D[L1-1, L2-1]`` itself (no
  root). For univariate series it equals dtaidistance with ``inner_dist="euclidean"``; for
  several channels it is the L1 (Manhattan) sum over channels, which neither peer offers.
* **Sakoe-Chiba band** ``radius=r`` (``None``: no band). Cell ``(i, j)`` is allowed when
  ``min(0, L2 - L1) - r <= j - i <= max(0, L2 - L1) + r``. For equal lengths that is
  ``|i - j| <= r``; for unequal lengths the band is the strip between the diagonal from
  ``(0, 0)`` and the diagonal into ``(L1-1, L2-1)``, widened by ``r`` on both sides, so
  ``(L1-1, L2-1)`` is always reachable (this is not a band around the scaled diagonal
  ``j = i * L2 / L1``). This is the same set of cells as tslearn
  ``sakoe_chiba_radius=r`` and dtaidistance ``window=r + 1`` (dtaidistance keeps
  ``|i - j| < window``, widened by the length difference in the same way). ``radius=0`` with
  equal lengths is the Euclidean (``"squared"``) or Manhattan (``"abs"``) distance.

**Kernels** (:mod:`hrcjax.primitives.dtw.kernels`). The DP runs along anti-diagonals with
``lax.scan``, a block of test x train pairs per wavefront vector, and computes only the band's
cells: in band coordinates (any band; no band for short series) or, without a band for long
series, pipelining consecutive pair blocks so that every lane is a DP cell.

Both kernels compute ``c + min(up, left, diag)`` with the same local cost, so they return the
same values bit for bit.

Memory is bounded by the pair block (a few wavefronts of ``width x bm x bn``) plus the inputs
and the ``(M, N)`` output, so thousands x thousands of pairs fit; the blocks are iterated inside
the jitted call (``lax.scan`` / ``lax.map``), one block shape per call. ``M`` and ``N`` are
padded up to whole blocks (padding pairs are computed and dropped).

Dtype: computations use the inputs' floating dtype (float32 or float64; float64 needs
``jax.enable_x64``, otherwise JAX stores it as float32). Integer input is cast to the default
float dtype.

Optional exact pruning for nearest-neighbour search: :func:`lb_keogh` (a lower bound of the
banded DTW for equal lengths) and :func:`dtw_nearest_neighbours`, which only runs the full DTW
on candidates whose bound can still beat the current k-th best.

Modules:

* :mod:`~hrcjax.primitives.dtw.inputs` -- the input checks;
* :mod:`~hrcjax.primitives.dtw.plan` -- band cells, kernel choice, schedule and pair blocks;
* :mod:`~hrcjax.primitives.dtw.kernels` -- the two wavefront kernels;
* :mod:`~hrcjax.primitives.dtw.matrix` -- :func:`dtw_distance_matrix`, :func:`dtw_distance`;
* :mod:`~hrcjax.primitives.dtw.pruning` -- :func:`lb_keogh`, :func:`dtw_nearest_neighbours`.
"""

from hrcjax.primitives.dtw.inputs import Cost
from hrcjax.primitives.dtw.matrix import dtw_distance, dtw_distance_matrix
from hrcjax.primitives.dtw.plan import dtw_cells, dtw_visited_cells
from hrcjax.primitives.dtw.pruning import dtw_nearest_neighbours, lb_keogh

__all__ = [
    "Cost",
    "dtw_distance_matrix",
    "dtw_distance",
    "dtw_cells",
    "dtw_visited_cells",
    "lb_keogh",
    "dtw_nearest_neighbours",
]
