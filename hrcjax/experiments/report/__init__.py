"""The reproduction report: the thesis's printed values beside hrcjax's, with one verdict rule.

Modules:

- :mod:`~hrcjax.experiments.report.values`: the thesis's printed values (every number a
  reproduction compares to, with its s.d. where printed and the sentence it comes from,
  verbatim), read from the package file ``hrcjax/experiments/thesis_values.yaml``, and the
  markers the chapters' plots draw from them;
- :mod:`~hrcjax.experiments.report.verdict`: the rule applied to every row: *reproduced* (the
  thesis value inside hrcjax's 95% interval), else *within the thesis's s.d.*, else *not
  reproduced*;
- :mod:`~hrcjax.experiments.report.measures`: hrcjax's number for a thesis value, read from a
  chapter's result files (a point, the lowest point of a curve, a difference, a first budget);
- :mod:`~hrcjax.experiments.report.build`: ``REPORT.md`` of an output folder, written by
  ``hrcjax reproduce`` at its end and by ``hrcjax report DIR``.

Covers thesis Chs 3-5 and Appendix A (Tables 3.2, Figs 4.5-4.13, 5.1-5.4, A.3).
"""

from hrcjax.experiments.report.build import build_report, chapter_dirs, write_report
from hrcjax.experiments.report.values import Figure, Marker, ThesisValue, load_values, markers

__all__ = ["Figure", "Marker", "ThesisValue", "build_report", "chapter_dirs", "load_values",
           "markers", "write_report"]
