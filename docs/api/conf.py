"""Sphinx configuration of the hrcjax API reference (generated from the docstrings).

Build (the ``docs`` extra, ``pip install -e '.[docs]'``)::

    .venv/bin/python -m sphinx -W --keep-going -b html docs/api docs/_build/api

Choices, and why:

* **Sphinx autodoc + napoleon**, as dynamax and optax publish theirs: the docstrings are
  Google style (``Args:`` / ``Returns:``) with reST roles (``:func:``, ``:class:``, ``:mod:``,
  ``:data:``), which is what napoleon and Sphinx's Python domain read.
* **One entry per object, where it is defined.** Each page names packages in the directive
  ``hrcjax-modules`` defined below, which gives every module of them (found by walking the
  package, so a new module needs no edit here) a section: the module's docstring, the public
  names (``__all__``; without one, the names the module defines) that the module defines
  itself, and links from the names it re-exports to where they are documented. So ``fit_em``
  is documented once, in ``hrcjax.hmm.bernoulli.em``, and ``hrcjax.hmm`` and
  ``hrcjax.hmm.bernoulli`` list it as re-exported. A name in ``__all__`` that the module lacks
  fails the build.
* **Strict references (``nitpicky``), no network.** The build machine and CI reach package
  registries only, so intersphinx inventories (docs.python.org, numpy, jax) cannot be
  downloaded, and none is configured. Instead, a reference that Sphinx cannot resolve goes
  to :func:`resolve_reference`, which looks the name up the way a reader of the docstring
  would: in the module (and class) the docstring belongs to, then in the packages above it,
  then as an absolute name. A name that is an hrcjax object links to where that object is
  documented, and fails the build if it is not documented; a name that is an existing object
  of another library (``jax.Array``, ``numpy.ndarray``, ``int``, ``typing.Any``) is shown as
  plain text; a name that exists nowhere fails the build. So a misspelt, moved or private
  target in a docstring fails ``-W``, and external types need no ignore list (in signatures,
  private types and type variables are shown as plain text).
* **Every public module is on a page**: a module of ``hrcjax`` (except the command line,
  ``hrcjax.cli``, whose reference is ``hrcjax --help``) that no page documents fails the build.
* Nothing is generated into the source folder (no autosummary, no recursion into private
  modules): the build is one pass, about 25 s on 2 cores, most of it importing the package.
"""

from __future__ import annotations

import ast
import builtins
import functools
import importlib
import inspect
import pkgutil
import sys
import typing
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import directives
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import hrcjax  # noqa: E402  (after the path above, so the checkout's package is documented)

project = "hrcjax"
author = "hrcjax authors"
copyright = "hrcjax authors"  # noqa: A001  (Sphinx's name)
release = version = hrcjax.__version__

extensions = ["sphinx.ext.autodoc", "sphinx.ext.napoleon"]
exclude_patterns = ["_build"]
html_theme = "alabaster"
html_static_path: list[str] = []
html_title = f"hrcjax {release} API reference"

nitpicky = True
# Google-style docstrings; ``Attributes:`` sections become attribute entries (targets of
# ``:attr:``), return types stay in the text.
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = False
# The fields' annotations are in the class signature already (and name ``jax.Array`` by its
# implementation module); the ``Attributes:`` text gives shapes and dtypes.
napoleon_attr_annotations = False
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_class_signature = "mixed"
# The ``docs`` extra installs gymnax (the optional extra ``gym``), so the adapter
# ``hrcjax.rl.gymnax_env`` is documented against the real library, not a mock.

logger = logging.getLogger("hrcjax.docs")
PACKAGE = "hrcjax"
UNDOCUMENTED_PACKAGES = ("hrcjax.cli",)


# --------------------------------------------------------------------------------------------
# what a module defines and what it re-exports, read from its source


def _module(name: str):
    """The imported module ``name`` or None."""
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


_BINDINGS: dict[str, tuple[set[str], dict[str, tuple[str, str | None]]]] = {}


def _bindings(modname: str) -> tuple[set[str], dict[str, tuple[str, str | None]]]:
    """(names the module's top level defines, {name: (module, attribute or None)} it imports)."""
    if modname in _BINDINGS:
        return _BINDINGS[modname]
    module = sys.modules[modname]
    defined: set[str] = set()
    imported: dict[str, tuple[str, str | None]] = {}
    path = getattr(module, "__file__", None)
    if path and path.endswith(".py"):
        tree = ast.parse(Path(path).read_text(encoding="utf-8"))
        package = modname if path.endswith("__init__.py") else modname.rpartition(".")[0]
        _walk(tree.body, package, defined, imported)
    _BINDINGS[modname] = (defined, imported)
    return defined, imported


def _walk(body, package: str, defined: set[str], imported: dict) -> None:
    for stmt in body:
        if isinstance(stmt, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            defined.add(stmt.name)
        elif isinstance(stmt, ast.Assign | ast.AnnAssign):
            targets = stmt.targets if isinstance(stmt, ast.Assign) else [stmt.target]
            for target in targets:
                for node in ast.walk(target):
                    if isinstance(node, ast.Name):
                        defined.add(node.id)
        elif isinstance(stmt, ast.ImportFrom):
            base = stmt.module or ""
            if stmt.level:
                parts = package.split(".")
                parts = parts[: len(parts) - stmt.level + 1]
                base = ".".join(parts + ([stmt.module] if stmt.module else []))
            for alias in stmt.names:
                imported[alias.asname or alias.name] = (base, alias.name)
        elif isinstance(stmt, ast.Import):
            for alias in stmt.names:
                if alias.asname:
                    imported[alias.asname] = (alias.name, None)
        elif isinstance(stmt, ast.If | ast.Try):
            for block in (stmt.body, stmt.orelse, *(h.body for h in getattr(stmt, "handlers", ()))):
                _walk(block, package, defined, imported)


def _public_names(modname: str) -> list[str]:
    module = sys.modules[modname]
    names = getattr(module, "__all__", None)
    if names is None:
        defined, _ = _bindings(modname)
        names = sorted(n for n in defined if not n.startswith("_"))
    return list(names)


def canonical(modname: str, name: str, depth: int = 0) -> tuple[str, str] | None:
    """(module, name) where ``modname.name`` is defined, following re-exports; None if external.

    A submodule gives (its module name, "").
    """
    module = _module(modname)
    if module is None or depth > 20:
        return None
    sub = f"{modname}.{name}"
    obj = getattr(module, name, None)
    if inspect.ismodule(obj) or (obj is None and _module(sub) is not None and sub in sys.modules):
        target = obj.__name__ if inspect.ismodule(obj) else sub
        return (target, "") if target.startswith(PACKAGE) else None
    defined, imported = _bindings(modname)
    if name in defined:
        # An alias of another library's class or function (``Array = jax.Array``) is theirs.
        plain = _unwrap(obj)
        owned = inspect.isclass(obj) or inspect.isfunction(plain) or inspect.isbuiltin(plain)
        owner = getattr(plain, "__module__", None) if owned else None
        if owner is not None and not owner.startswith(PACKAGE):
            return None
        # ``Name = other_module.Name``: documented where it is defined.
        qualname = getattr(plain, "__qualname__", "") if owned else ""
        if owner and owner != modname and "<" not in qualname:
            home = _module(owner)
            if home is not None and getattr(home, qualname.split(".")[0], None) is obj:
                return canonical(owner, qualname.split(".")[0], depth + 1)
        return modname, name
    if name in imported:
        source, attr = imported[name]
        if not source.startswith(PACKAGE):
            return None
        if attr is None:
            return source, ""
        return canonical(source, attr, depth + 1)
    # Names made by a module ``__getattr__`` (lazy imports): where the object says it is from.
    if obj is not None:
        owner = getattr(_unwrap(obj), "__module__", None)
        qualname = getattr(obj, "__qualname__", None)
        if owner and qualname and owner.startswith(PACKAGE) and owner != modname:
            return canonical(owner, qualname.split(".")[0], depth + 1)
    return None


def _unwrap(obj):
    try:
        return inspect.unwrap(obj)
    except ValueError:  # a cycle of __wrapped__ (mock objects)
        return obj


def canonical_path(modname: str, attrs: list[str]) -> str | None:
    """The documented name of ``modname.attr0.attr1...`` (modules on the way followed)."""
    while attrs:
        where = canonical(modname, attrs[0])
        if where is None:
            return None
        if where[1] == "":
            modname, attrs = where[0], attrs[1:]
            continue
        return ".".join([where[0], where[1], *attrs[1:]])
    return modname


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    # Functions, also jitted (``__wrapped__``) or partial ones; a typing alias is data.
    if inspect.isfunction(_unwrap(obj)) or isinstance(obj, functools.partial):
        return "function"
    return "data"


# --------------------------------------------------------------------------------------------
# the ``hrcjax-modules`` directive


def module_lines(modname: str) -> list[str]:
    """reST of one module: its docstring, the public names it defines, links to its re-exports."""
    module = _module(modname)
    if module is None:
        raise ValueError(f"cannot import {modname}")
    lines = [f".. automodule:: {modname}", ""]
    exported: list[str] = []
    for name in _public_names(modname):
        if not hasattr(module, name):
            raise ValueError(f"{modname}.__all__ names {name!r}, which the module does not have")
        where = canonical(modname, name)
        if where == (modname, name):
            obj = getattr(module, name)
            kind = _kind(obj)
            lines.append(f".. auto{kind}:: {modname}.{name}")
            if kind in ("class", "exception"):
                lines += ["   :members:", "   :show-inheritance:"]
            elif kind == "data":
                lines.append("   :no-value:")
            lines.append("")
        elif where is None:
            exported.append(f"``{name}`` (another library's)")
        elif where[1] == "":
            exported.append(f":mod:`{name} <{where[0]}>`")
        else:
            exported.append(f":obj:`{name} <{where[0]}.{where[1]}>`")
    if exported:
        lines += [".. rubric:: Re-exported here", "", ", ".join(exported), ""]
    return lines


def submodules(modname: str) -> list[str]:
    """``modname`` and, for a package, its public modules, depth first in name order."""
    module = _module(modname)
    if module is None:
        raise ValueError(f"cannot import {modname}")
    out = [modname]
    if hasattr(module, "__path__"):
        for info in sorted(pkgutil.iter_modules(module.__path__), key=lambda i: i.name):
            if not info.name.startswith("_"):
                out += submodules(f"{modname}.{info.name}")
    return out


class ModulesDirective(SphinxDirective):
    """``.. hrcjax-modules:: NAME ...``: a section per module, packages with all their modules.

    ``:exclude: NAME ...`` leaves out modules (and their modules) that another page has.
    """

    required_arguments = 1
    optional_arguments = 20
    has_content = False
    option_spec = {"exclude": directives.unchanged}

    def run(self) -> list[nodes.Node]:
        exclude = tuple(self.options.get("exclude", "").split())
        lines: list[str] = []
        try:
            for root in self.arguments:
                for modname in submodules(root):
                    if modname in exclude or modname.startswith(tuple(e + "." for e in exclude)):
                        continue
                    title = f"``{modname}``"
                    lines += [title, "-" * len(title), "", *module_lines(modname)]
        except ValueError as e:
            raise self.error(f"hrcjax-modules: {e}") from e
        return self.parse_text_to_nodes("\n".join(lines), allow_section_headings=True)


# --------------------------------------------------------------------------------------------
# references: hrcjax objects link where they are documented, other libraries' are plain text


def _lookup(path: str):
    """The object a dotted path names (module prefix imported, the rest by attribute), or a
    sentinel; the module part is the longest importable prefix."""
    parts = path.split(".")
    for cut in range(len(parts), 0, -1):
        modname = ".".join(parts[:cut])
        # Import only under hrcjax or a library already loaded (its submodules, e.g. scipy.stats).
        if parts[0] not in sys.modules and parts[0] != PACKAGE:
            continue
        module = _module(modname)
        if module is None:
            continue
        obj = module
        for part in parts[cut:]:
            try:
                obj = getattr(obj, part)
            except AttributeError:
                obj = _MISSING
                break
        return modname, parts[cut:], obj
    if len(parts) == 1 and hasattr(builtins, path):
        return "builtins", parts, getattr(builtins, path)
    return None, [], _MISSING


_MISSING = object()


def _candidates(target: str, modname: str | None, classname: str | None) -> list[str]:
    out = []
    scopes = []
    if modname:
        if classname:
            scopes.append(f"{modname}.{classname}")
        parts = modname.split(".")
        scopes += [".".join(parts[:i]) for i in range(len(parts), 0, -1)]
    for scope in scopes:
        out.append(f"{scope}.{target}")
    out.append(target)
    return out


def resolve_reference(app, env, node, contnode):
    """``missing-reference``: resolve a Python name as the docstring's reader would."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"].lstrip(".~")
    domain = env.get_domain("py")
    for candidate in _candidates(target, node.get("py:module"), node.get("py:class")):
        modname, rest, obj = _lookup(candidate)
        if obj is _MISSING:
            continue
        if isinstance(obj, typing.TypeVar):
            return contnode  # a type variable of a signature
        if modname.startswith(PACKAGE):
            name = canonical_path(modname, rest)
            if name is None:
                return contnode  # another library's object, re-exported by hrcjax
            private = any(p.startswith("_") and not p.startswith("__") for p in name.split("."))
            if private and node.source is None:
                return contnode  # a private type in a public signature: plain text
            if name in domain.objects or name in domain.modules:
                new = node.deepcopy()
                new["reftarget"] = name
                for key in ("refspecific", "py:module", "py:class"):
                    new.attributes.pop(key, None)
                return domain.resolve_xref(env, node["refdoc"], app.builder, "obj", name,
                                           new, contnode)
            # An hrcjax object that no page documents: the warning fails the build.
            logger.warning("reference %r is %s, which no page documents", target, name,
                           location=node, type="ref", subtype="hrcjax")
            return contnode
        return contnode  # an existing object of another library or of Python: plain text
    # In signatures Sphinx names some classes by their defining module
    # (``jax.jaxlib._jax.Array`` for ``jax.Array``): there, a dotted name under an installed
    # library other than hrcjax is theirs. A docstring's reference must name a real object.
    top = target.split(".")[0]
    if node.source is None and "." in target and top != PACKAGE and top in sys.modules:
        return contnode
    return None


# --------------------------------------------------------------------------------------------
# skips and the completeness check


def data_docstring(app, what, name, obj, options, lines):
    """Data and attributes: no docstring of the value's type (``dict``'s for an undocumented
    dict), and no napoleon inline type (``"Text: more"`` is prose, not ``type: description``):
    an empty comment first makes napoleon read all of it as description."""
    if what not in ("data", "attribute") or not lines:
        return
    type_doc = inspect.getdoc(type(obj)) or ""
    if type_doc and lines[0].strip() == type_doc.splitlines()[0].strip():
        lines[:] = []
        return
    lines[:0] = ["..", ""]


def factory_defaults(app, what, name, obj, options, signature, return_annotation):
    """A dataclass field's ``default_factory`` shows as ``<factory>``, which is no Python
    expression: Sphinx then cannot parse the signature. Shown as ``...`` instead."""
    if signature and "<factory>" in signature:
        return signature.replace("<factory>", "..."), return_annotation
    return None


def skip_member(app, what, name, obj, skip, options):
    """Skip members that are not hrcjax's own: NamedTuple field aliases (documented by the
    class's ``Attributes:``) and methods that flax or NamedTuple add to a class."""
    doc = getattr(obj, "__doc__", None) or ""
    if what in ("class", "exception") and doc.startswith("Alias for field number"):
        return True
    owner = getattr(obj, "__module__", None)
    if what in ("class", "exception") and callable(obj) and owner and not owner.startswith(
        PACKAGE
    ):
        return True
    return None


def check_all_documented(app, env):
    """Every public module of hrcjax (the command line aside) is on a page."""
    if not app.config.hrcjax_all_modules:
        return
    documented = env.get_domain("py").modules
    missing = []
    for info in pkgutil.walk_packages(hrcjax.__path__, prefix=f"{PACKAGE}."):
        name = info.name
        if name.startswith(UNDOCUMENTED_PACKAGES) or any(
            part.startswith("_") for part in name.split(".")
        ):
            continue
        if name not in documented:
            missing.append(name)
    for name in missing:
        logger.warning("module %s is on no page of the API reference", name)


def setup(app):
    # -D hrcjax_all_modules=0 turns the completeness check off (the one-page builds of tests).
    app.add_config_value("hrcjax_all_modules", True, "env", bool)
    app.add_directive("hrcjax-modules", ModulesDirective)
    app.connect("missing-reference", resolve_reference)
    app.connect("autodoc-skip-member", skip_member)
    app.connect("autodoc-process-signature", factory_defaults)
    app.connect("autodoc-process-docstring", data_docstring, priority=100)  # before napoleon
    app.connect("env-check-consistency", check_all_documented)
    return {"parallel_read_safe": False}
