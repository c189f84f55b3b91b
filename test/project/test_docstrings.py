"""Every parameter of the public API is documented, numpydoc style (as python-control checks).

The public API is what each module of both packages lists in ``__all__``: its functions, its
classes' constructors and their public methods. Each one's ``Parameters`` section (parsed by
numpydoc's own ``docscrape``, the class's docstring for a constructor) names exactly the
signature's parameters: none missing, none left over from an older signature. A dataclass's
fields are its data, documented beside each field, and are not checked here.
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import pkgutil

import pytest

numpydoc = pytest.importorskip("numpydoc.docscrape")

PACKAGES = ("flexlink_control", "flexlink_sim")


def _modules():
    for name in PACKAGES:
        pkg = importlib.import_module(name)
        yield pkg
        for m in pkgutil.walk_packages(pkg.__path__, name + "."):
            yield importlib.import_module(m.name)


def _public_callables():
    """(module, qualified name, the callable, its docstring) for the public API."""
    for mod in _modules():
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name, None)
            if getattr(obj, "__module__", None) != mod.__name__:
                continue  # re-exported: checked where it is defined
            where = f"{mod.__name__}.{name}"
            if inspect.isfunction(obj):
                yield mod.__name__, where, obj, obj.__doc__
            elif inspect.isclass(obj):
                if (
                    not dataclasses.is_dataclass(obj)
                    and not getattr(obj, "_is_protocol", False)  # a structural type: never built
                    and "__init__" in obj.__dict__
                ):
                    yield mod.__name__, where, obj.__init__, obj.__doc__
                for k, v in obj.__dict__.items():
                    if k.startswith("_"):
                        continue
                    f = v.__func__ if isinstance(v, (classmethod, staticmethod)) else v
                    if inspect.isfunction(f):
                        yield mod.__name__, f"{where}.{k}", f, f.__doc__


def _signature_names(f) -> list[str]:
    out = []
    for i, p in enumerate(inspect.signature(f).parameters.values()):
        if i == 0 and p.name in ("self", "cls"):
            continue
        out.append(p.name)
    return out


def _documented(doc: str | None) -> list[str]:
    """The names of a docstring's Parameters section ("a, b : float" names two)."""
    if not doc:
        return []
    parsed = numpydoc.NumpyDocString(inspect.cleandoc(doc))
    names = []
    for p in parsed["Parameters"] + parsed["Other Parameters"]:
        names += [n.strip().lstrip("*") for n in p.name.split(",") if n.strip()]
    return names


def _mismatches() -> list[tuple[str, str]]:
    """(module, message) for every public callable whose Parameters do not match."""
    bad = []
    for module, where, f, doc in _public_callables():
        want = _signature_names(f)
        if not want:
            continue
        have = _documented(doc)
        missing = [n for n in want if n not in have]
        extra = [n for n in have if n not in want]
        parts = []
        if missing:
            parts.append(f"undocumented {', '.join(missing)}")
        if extra:
            parts.append(f"documented but not parameters: {', '.join(extra)}")
        if parts:
            bad.append((module, f"{where}: {'; '.join(parts)}"))
    return bad


def test_every_public_parameter_is_documented():
    bad = [msg for _, msg in _mismatches()]
    assert not bad, f"{len(bad)} public callables:\n" + "\n".join(bad)


def test_the_check_sees_a_missing_parameter():
    """The check itself: a function whose docstring lacks one parameter is reported."""

    def f(a, b):
        """Add.

        Parameters
        ----------
        a : float
            One.
        """

    assert _signature_names(f) == ["a", "b"] and _documented(f.__doc__) == ["a"]
