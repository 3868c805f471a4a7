"""Every public function, class and method of the documented modules has a numpydoc
docstring that names each of its parameters and says what it returns.

The rules (numpydoc's style guide, https://numpydoc.readthedocs.io/en/latest/format.html):

- public: a name that does not start with ``_``, defined in the module itself (not
  imported into it); for a class, the methods and properties defined in its own body;
- every parameter of ``inspect.signature`` is listed in a ``Parameters`` (or ``Other
  Parameters``) section as ``name : type`` (several names may share an entry:
  ``x, y : float``); ``self`` and ``cls`` are never listed; ``*args`` and ``**kwargs`` are
  listed as ``*args`` and ``**kwargs`` (numpydoc asks for them like any other parameter);
- a class documents its constructor's parameters in the class docstring (numpydoc's
  convention); a ``typing.Protocol`` has no constructor to document;
- a function or method that returns something (a return annotation other than ``None``,
  or, without an annotation, a ``return`` with a value) has a ``Returns`` (or ``Yields``)
  section; ``__init__`` and properties have none (a property's docstring says what it is);
- a listed parameter that the signature does not have is an error too (stale docs).

Add a module (or ``package.*``) to ``MODULES`` to hold it to the same rules.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import re
import textwrap
from collections.abc import Callable, Iterator
from typing import Any

import pytest

# A name ending in ".*" stands for every public submodule of that package.
MODULES = [
    "uavmission.core.*",
    "uavmission.planners.base",
    "uavmission.planners.rollout",
    "uavmission.estimators.*",
    "uavmission.exporters.base",
    "uavmission.exporters.build",
    "uavmission.exporters.readback",
    "uavmission.plants.base",
    "uavmission.api.*",
    "uavmission.sweep.*",
    "uavmission.runner.*",
    "uavmission.vehicles.*",
    "uavmission.geo.*",
]

PARAMETER_SECTIONS = ("Parameters", "Other Parameters")
RETURN_SECTIONS = ("Returns", "Yields")
NO_RETURN = (None, "None", "NoReturn", "typing.NoReturn")


def sections(doc: str) -> dict[str, list[str]]:
    """The numpydoc sections of ``doc``: title -> the lines under its dashed underline."""
    lines = inspect.cleandoc(doc).splitlines()
    found: dict[str, list[str]] = {}
    title = None
    i = 0
    while i < len(lines):
        line = lines[i]
        underline = lines[i + 1].strip() if i + 1 < len(lines) else ""
        if line.strip() and underline and set(underline) == {"-"} and (
                len(underline) >= len(line.strip())):
            title = line.strip()
            found[title] = []
            i += 2
            continue
        if title is not None:
            found[title].append(line)
        i += 1
    return found


def documented_parameters(doc: str) -> list[str]:
    """Names listed in the parameter sections (entries start in the section's first column)."""
    names: list[str] = []
    for title, body in sections(doc).items():
        if title not in PARAMETER_SECTIONS:
            continue
        for line in body:
            if not line.strip() or line[0].isspace():
                continue
            head = line.split(" : ")[0].rstrip(":").strip()
            names += [n.strip() for n in head.split(",") if n.strip()]
    return names


def public_objects(module_name: str) -> Iterator[tuple[str, Any, str]]:
    """(qualified name, object, kind) of every public function, class, method, property."""
    module = importlib.import_module(module_name)
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
            continue
        if inspect.isfunction(obj):
            yield name, obj, "function"
        elif inspect.isclass(obj):
            yield name, obj, "class"
            for attr, member in vars(obj).items():
                if attr.startswith("_"):
                    continue
                if isinstance(member, property):
                    yield f"{name}.{attr}", member, "property"
                elif isinstance(member, staticmethod):
                    yield f"{name}.{attr}", member.__func__, "staticmethod"
                elif isinstance(member, classmethod):
                    yield f"{name}.{attr}", member.__func__, "method"
                elif inspect.isfunction(member):
                    yield f"{name}.{attr}", member, "method"


def returns_something(func: Callable[..., Any]) -> bool:
    annotation = inspect.signature(func).return_annotation
    if annotation is not inspect.Signature.empty:
        return annotation not in NO_RETURN
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError):
        return False
    body = tree.body[0]
    nested = {id(n) for node in ast.walk(body) if node is not body
              and isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda)
              for n in ast.walk(node)}
    return any(isinstance(n, ast.Return) and n.value is not None and id(n) not in nested
               for n in ast.walk(body))


def expected_parameters(obj: Any, kind: str) -> list[str]:
    if kind == "class":
        if getattr(obj, "_is_protocol", False):
            return []
        try:
            signature = inspect.signature(obj)
        except (TypeError, ValueError):
            return []
        params = list(signature.parameters.values())
    else:
        params = list(inspect.signature(obj).parameters.values())
        if kind == "method" and params and params[0].name in ("self", "cls"):
            params = params[1:]
    names = []
    for p in params:
        if p.kind is p.VAR_POSITIONAL:
            names.append(f"*{p.name}")
        elif p.kind is p.VAR_KEYWORD:
            names.append(f"**{p.name}")
        else:
            names.append(p.name)
    return names


def problems(qualname: str, obj: Any, kind: str) -> list[str]:
    doc = inspect.getdoc(obj) if kind != "property" else obj.__doc__
    if not doc or not doc.strip():
        return [f"{qualname}: no docstring"]
    if kind == "property":
        return []
    found: list[str] = []
    listed = documented_parameters(doc)
    normalised = {n.lstrip("*") for n in listed}
    wanted = expected_parameters(obj, kind)
    for name in wanted:
        if name not in listed and name.lstrip("*") not in normalised:
            found.append(f"{qualname}: parameter {name!r} is not in its Parameters section")
    for name in listed:
        if name.lstrip("*") not in {w.lstrip("*") for w in wanted}:
            found.append(f"{qualname}: documents {name!r}, which it does not take")
    if kind != "class" and returns_something(obj) and not (
            set(sections(doc)) & set(RETURN_SECTIONS)):
        found.append(f"{qualname}: returns a value but has no Returns section")
    return found


def expand(names: list[str]) -> list[str]:
    """Module names, with each ``package.*`` replaced by the package's public submodules."""
    out: list[str] = []
    for name in names:
        if not name.endswith(".*"):
            out.append(name)
            continue
        package = importlib.import_module(name[:-2])
        subs = sorted(info.name for info in pkgutil.iter_modules(package.__path__)
                      if not info.name.startswith("_"))
        assert subs, f"{name}: the package has no public submodules"
        out += [f"{package.__name__}.{sub}" for sub in subs]
    return out


CHECKED = expand(MODULES)
ITEMS = [(module, qualname, obj, kind)
         for module in CHECKED for qualname, obj, kind in public_objects(module)]


@pytest.mark.parametrize("module", CHECKED)
def test_module_has_public_objects(module: str) -> None:
    mod = importlib.import_module(module)
    exported = [getattr(mod, name) for name in getattr(mod, "__all__", [])]
    # a module that only gives other modules' objects a second name is checked where they
    # are defined; every name it exports must be defined (and so checked) in the package
    if exported and all(getattr(o, "__module__", "").startswith("uavmission.")
                        and o.__module__ != module for o in exported if callable(o)):
        return
    assert any(m == module for m, *_ in ITEMS), f"{module}: nothing public to check"


@pytest.mark.parametrize(("module", "qualname", "obj", "kind"), ITEMS,
                         ids=[f"{m.removeprefix('uavmission.')}.{q}" for m, q, *_ in ITEMS])
def test_public_object_is_documented(module: str, qualname: str, obj: Any, kind: str) -> None:
    found = problems(f"{module}.{qualname}", obj, kind)
    assert not found, "\n".join(found)


def test_the_checker_finds_what_is_missing() -> None:
    def documented(a: int, *rest: int, b: float = 1.0, **options: Any) -> int:
        """Sum.

        Parameters
        ----------
        a, b : int
            Two numbers.
        *rest : int
            More.
        **options
            Ignored.

        Returns
        -------
        int
        """
        return a

    def undocumented(a: int, c: int) -> int:
        """Sum.

        Parameters
        ----------
        a : int
            A number.
        d : int
            Not a parameter.
        """
        return a + c

    def no_annotation(a):
        """Identity.

        Parameters
        ----------
        a : object
            Anything.
        """
        return a

    assert problems("documented", documented, "function") == []
    assert problems("undocumented", undocumented, "function") == [
        "undocumented: parameter 'c' is not in its Parameters section",
        "undocumented: documents 'd', which it does not take",
        "undocumented: returns a value but has no Returns section",
    ]
    assert problems("no_annotation", no_annotation, "function") == [
        "no_annotation: returns a value but has no Returns section"]
    assert re.search("no docstring", problems("lambda", lambda: None, "function")[0])
