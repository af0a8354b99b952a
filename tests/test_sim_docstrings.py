"""Every public callable of selfsense.sim documents every parameter (numpydoc)."""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

MODULES = [
    "selfsense.sim",
    "selfsense.sim.waveforms",
    "selfsense.sim.ripple",
    "selfsense.sim.run",
    "selfsense.sim.presets",
    "selfsense.sim.config",
]


def _public():
    seen = {}
    for name in MODULES:
        mod = importlib.import_module(name)
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if callable(obj) and not inspect.ismodule(obj) and id(obj) not in seen:
                seen[id(obj)] = (f"{name}.{attr}", obj)
    return list(seen.values())


def _params(obj):
    try:
        sig = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [
        n
        for n, p in sig.parameters.items()
        if n not in ("self", "cls")
        and not n.startswith("_")
        and p.kind is not inspect.Parameter.VAR_POSITIONAL
    ]


CASES = _public()


@pytest.mark.parametrize("name,obj", CASES, ids=[c[0] for c in CASES])
def test_documents_its_parameters(name, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc, f"{name} has no docstring"
    missing = [
        p
        for p in _params(obj)
        if not re.search(rf"^\s*(\*\*)?(\w+\s*,\s*)*{re.escape(p)}\s*(,\s*\w+\s*)*(:|$)", doc, re.M)
    ]
    assert not missing, f"{name}: undocumented parameters {missing}"
