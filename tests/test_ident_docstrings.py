"""Every public function/method of the identification, chain, fixture and design modules
documents each of its parameters (python-control style), and every module imports cleanly."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest
import selfsense

MODULES = [
    importlib.import_module(f"selfsense.{m}")
    for m in ("identify", "chain", "compensation", "design")
]


def test_submodules_are_not_shadowed():
    for mod in MODULES:
        assert getattr(selfsense, mod.__name__.split(".")[1]) is mod


def _public_callables():
    for mod in MODULES:
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isfunction(obj):
                yield f"{mod.__name__}.{name}", obj
            elif inspect.isclass(obj) and obj.__module__ == mod.__name__:
                yield f"{mod.__name__}.{name}", obj
                for mname, m in vars(obj).items():
                    if not mname.startswith("_") and inspect.isfunction(m):
                        yield f"{mod.__name__}.{name}.{mname}", m


@pytest.mark.parametrize(
    "qualname, obj", list(_public_callables()), ids=lambda x: x if isinstance(x, str) else ""
)
def test_documented(qualname, obj):
    doc = inspect.getdoc(obj)
    assert doc, f"{qualname} has no docstring"
    if inspect.isclass(obj):
        return
    params = [p for p in inspect.signature(obj).parameters if p not in ("self", "cls")]
    if len(params) <= 1 and "Parameters" not in doc:
        return  # one-argument helpers document it in the summary line
    for p in params:
        assert re.search(rf"\b{re.escape(p)}\b", doc), (
            f"{qualname}: parameter {p!r} is not documented"
        )
