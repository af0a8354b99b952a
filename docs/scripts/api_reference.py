"""Write docs/api.md, the API reference, from the public names' docstrings.

Usage: ``python docs/scripts/api_reference.py``
"""

from __future__ import annotations

import importlib
import inspect
from pathlib import Path

MODULES = [
    "selfsense",
    "selfsense.demod",
    "selfsense.chain",
    "selfsense.circuit",
    "selfsense.solve",
    "selfsense.identify",
    "selfsense.compensation",
    "selfsense.design",
    "selfsense.calibration",
    "selfsense.align",
    "selfsense.transducers",
    "selfsense.sim",
    "selfsense.control",
    "selfsense.control.controllers",
    "selfsense.pipeline",
    "selfsense.io",
    "selfsense.experiments",
    "selfsense.health",
    "selfsense.sim.faults",
]


def signature(obj) -> str:
    try:
        return str(inspect.signature(obj))
    except (TypeError, ValueError):
        return getattr(obj, "__text_signature__", None) or ""


def main() -> None:
    out = [
        "# API reference",
        "",
        "Generated from the docstrings by `python docs/scripts/api_reference.py`; units are SI throughout.",
        "",
    ]
    seen: set[int] = set()
    for name in MODULES:
        mod = importlib.import_module(name)
        out += [f"## `{name}`", "", (inspect.getdoc(mod) or "").strip(), ""]
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if id(obj) in seen or inspect.ismodule(obj) or not callable(obj):
                continue
            seen.add(id(obj))
            kind = "class" if inspect.isclass(obj) else "function"
            out += [
                f"### `{name}.{attr}`",
                "",
                f"```python\n{kind} {attr}{signature(obj)}\n```",
                "",
                (inspect.getdoc(obj) or "(no docstring)").strip(),
                "",
            ]
    path = Path(__file__).resolve().parents[1] / "api.md"
    path.write_text("\n".join(out) + "\n")
    print(f"wrote {path} ({len(seen)} names)")


if __name__ == "__main__":
    main()
