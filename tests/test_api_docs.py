"""The API reference (docs/api, Sphinx autodoc + napoleon) builds with warnings as errors.

``.ci/run`` builds it after the tests; here the same build runs into a temporary folder, and two
one-page projects with the same configuration check that the reference check is strict: names
of hrcjax (also re-exported or relative to the docstring's module) and of other libraries
resolve, and a reference to a name that does not exist fails the build. Skipped without the
``docs`` extra (``pip install -e '.[docs]'``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("sphinx")

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "docs" / "api"


def sphinx_build(src: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    cmd = [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", *extra,
           str(src), str(out)]
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_api_reference_builds_without_warnings(tmp_path):
    result = sphinx_build(CONF, tmp_path / "html", "-d", str(tmp_path / "doctrees"))
    assert result.returncode == 0, result.stdout + result.stderr
    page = (tmp_path / "html" / "hmm_bernoulli.html").read_text(encoding="utf-8")
    assert 'id="hrcjax.hmm.bernoulli.em.fit_em"' in page


PAGE = """Probe
=====

.. py:currentmodule:: hrcjax.hmm.bernoulli.inference

{refs}

.. hrcjax-modules:: hrcjax.tracing
"""


def one_page(tmp_path: Path, refs: str) -> subprocess.CompletedProcess:
    src = tmp_path / "src"
    src.mkdir(parents=True)
    (src / "index.rst").write_text(PAGE.format(refs=refs), encoding="utf-8")
    # -c: the reference's conf.py; the check that every module is on a page is off here.
    return sphinx_build(src, tmp_path / "html", "-c", str(CONF), "-D", "hrcjax_all_modules=0")


def test_references_resolve_the_way_a_reader_reads_them(tmp_path):
    refs = ("Relative to the module: :class:`BernoulliHMMParams`, :func:`fit_em`; re-exported: "
            ":func:`hrcjax.hmm.fit_em`; other libraries: :class:`jax.Array`, :class:`int`, "
            ":data:`typing.Any`; on this page: :func:`hrcjax.tracing.is_concrete`.")
    result = one_page(tmp_path, refs)
    # The hrcjax names are on no page of this one-page project: each one fails, naming where
    # it is documented in the full reference; the other libraries' names and is_concrete pass.
    out = result.stdout + result.stderr
    assert result.returncode != 0
    for target in ("hrcjax.hmm.bernoulli.model.BernoulliHMMParams",
                   "hrcjax.hmm.bernoulli.em.fit_em"):
        assert target in out, out
    for name in ("jax.Array", "typing.Any", "is_concrete", "target not found: int"):
        assert name not in out, out


def test_a_reference_to_a_missing_name_fails_the_build(tmp_path):
    good = one_page(tmp_path / "good", ":func:`hrcjax.tracing.is_concrete`, :class:`jax.Array`")
    assert good.returncode == 0, good.stdout + good.stderr
    # A misspelt hrcjax name, a misspelt name of another library, an existing private name.
    private = "hrcjax.sharding._AXIS"  # private: a docstring may not link to it
    bad = one_page(tmp_path / "bad", ":func:`hrcjax.tracing.is_concrete_enough`, "
                   f":class:`jax.Arrray`, :data:`{private}`")
    assert bad.returncode != 0
    for name in ("is_concrete_enough", "jax.Arrray", private):
        assert name in bad.stdout + bad.stderr, bad.stdout + bad.stderr
