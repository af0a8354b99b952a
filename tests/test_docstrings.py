"""Every public callable documents every parameter (numpydoc), package-wide."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

MODULES = [
    "selfsense",
    "selfsense.demod",
    "selfsense.pipeline",
    "selfsense.control",
    "selfsense.control.controllers",
    "selfsense.io",
    "selfsense.io.board",
    "selfsense.io.recording",
    "selfsense.chain",
    "selfsense.circuit",
    "selfsense.solve",
    "selfsense.identify",
    "selfsense.design",
    "selfsense.compensation",
    "selfsense.calibration",
    "selfsense.align",
    "selfsense.transducers",
    "selfsense.health",
    "selfsense.sim.faults",
]


def _public():
    seen = {}
    for name in MODULES:
        mod = importlib.import_module(name)
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if callable(obj) and not isinstance(obj, type(re)) and id(obj) not in seen:
                seen[id(obj)] = (f"{name}.{attr}", obj)
    return list(seen.values())


def _params(obj):
    target = obj.__init__ if inspect.isclass(obj) and obj.__init__ is not object.__init__ else obj
    try:
        sig = inspect.signature(obj if not inspect.isclass(obj) else target)
    except (TypeError, ValueError):
        return []
    return [
        n
        for n, p in sig.parameters.items()
        if n not in ("self", "cls")
        and not n.startswith("_")
        and p.kind is not inspect.Parameter.VAR_POSITIONAL
    ]


def _documented(obj, p):
    docs = [inspect.getdoc(obj) or ""]
    if inspect.isclass(obj):
        docs.append(inspect.getdoc(obj.__init__) or "")
    text = "\n".join(docs)
    # "p :", "p, q :", "p : type", "**p :" or a bare "p, q" line (numpydoc)
    return bool(
        re.search(rf"^\s*(\*\*)?(\w+\s*,\s*)*{re.escape(p)}\s*(,\s*\w+\s*)*(:|$)", text, re.M)
    )


CASES = _public()


@pytest.mark.parametrize("name,obj", CASES, ids=[c[0] for c in CASES])
def test_public_callable_documents_its_parameters(name, obj):
    import enum

    if inspect.isclass(obj) and issubclass(obj, (BaseException, enum.Enum)):
        assert inspect.getdoc(obj), f"{name} has no docstring"
        return
    doc = inspect.getdoc(obj)
    assert doc, f"{name} has no docstring"
    missing = [p for p in _params(obj) if not _documented(obj, p)]
    assert not missing, f"{name}: undocumented parameters {missing}"
