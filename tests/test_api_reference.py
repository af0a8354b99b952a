"""docs/api.md lists every public name (regenerate with docs/scripts/api_reference.py)."""

from __future__ import annotations

import importlib
import inspect
import runpy
from pathlib import Path

API = Path(__file__).resolve().parents[1] / "docs" / "api.md"
MODULES = runpy.run_path(str(API.parent / "scripts" / "api_reference.py"))["MODULES"]


def test_every_public_callable_is_in_the_api_reference():
    text = API.read_text()
    missing = []
    for name in MODULES:
        mod = importlib.import_module(name)
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if callable(obj) and not inspect.ismodule(obj) and f".{attr}`" not in text:
                missing.append(f"{name}.{attr}")
    assert not missing, f"regenerate docs/api.md: missing {missing}"
