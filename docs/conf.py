"""Sphinx configuration of the selfsense manual.

Sphinx with numpydoc and autodoc, as numpy, scipy and python-control build theirs: the
docstrings are numpydoc already, and autodoc reads the API reference from the installed
package at build time (the Rust extension included), so it is never committed. The pages
are Markdown (MyST). Build: ``bash scripts/docs.sh`` (warnings are errors; broken links
between pages are warnings).
"""

project = "selfsense"
author = "the selfsense developers"
copyright = "the selfsense developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "numpydoc",
]
# .rst only for numpydoc's autosummary, which looks for it; the pages are Markdown
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "scripts", "figures/README*"]
# `#section` links inside and between pages
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
# the members are listed by autodoc; numpydoc renders each docstring
numpydoc_show_class_members = False
autodoc_member_order = "bysource"
autodoc_typehints = "none"
html_theme = "alabaster"
html_title = "selfsense"

# --- the API reference, written from the package's public names when the build starts
# (not committed: docs/reference.md and docs/reference/ are generated)

#: The modules of the reference, in reading order; each public name (``__all__``) is
#: documented once, in the first module that exports it.
MODULES = [
    "selfsense",
    "selfsense.board",
    "selfsense.demod",
    "selfsense.chain",
    "selfsense.circuit",
    "selfsense.solve",
    "selfsense.identify",
    "selfsense.compensation",
    "selfsense.design",
    "selfsense.calibration",
    "selfsense.calibration.model",
    "selfsense.align",
    "selfsense.transducers",
    "selfsense.sim",
    "selfsense.sim.waveforms",
    "selfsense.sim.faults",
    "selfsense.control",
    "selfsense.control.controllers",
    "selfsense.pipeline",
    "selfsense.health",
    "selfsense.io",
    "selfsense.io.text",
    "selfsense.io.tables",
    "selfsense.experiments",
    "selfsense.experiments.emco",
    "selfsense.experiments.realtime",
    # the pure-Python twins of the fast paths, which the tests check the core against
    "selfsense.reference.chain",
    "selfsense.reference.demod",
    "selfsense.reference.identify",
    "selfsense.reference.solve",
]


def reference_pages() -> dict[str, str]:
    """The reference's pages (path below ``docs/`` → Markdown), one per module."""
    import importlib
    import inspect

    seen: set[int] = set()
    pages: dict[str, str] = {}
    for name in MODULES:
        mod = importlib.import_module(name)
        # not indexed: a module may share its name with a function the package exports
        # (``selfsense.align``), documented as such
        body = [f".. automodule:: {name}", "   :no-members:", "   :no-index:", ""]
        for attr in getattr(mod, "__all__", []):
            obj = getattr(mod, attr)
            if inspect.ismodule(obj) or id(obj) in seen:
                continue
            seen.add(id(obj))
            if inspect.isclass(obj):
                body += [f".. autoclass:: {name}.{attr}", "   :members:", ""]
            elif callable(obj):
                body += [f".. autofunction:: {name}.{attr}", ""]
            else:
                body += [f".. autodata:: {name}.{attr}", ""]
        pages[f"reference/{name}.md"] = "\n".join(
            [f"# `{name}`", "", "```{eval-rst}", *body, "```", ""]
        )
    index = [
        "# API reference",
        "",
        "Every public name of the package, from its docstring (SI units throughout),",
        "generated when the manual is built. A name is documented once, in the first module",
        "that exports it.",
        "",
        "```{toctree}",
        ":maxdepth: 1",
        "",
        *[f"reference/{name}" for name in MODULES],
        "```",
        "",
    ]
    pages["reference.md"] = "\n".join(index)
    return pages


def _write_reference(app) -> None:
    from pathlib import Path

    root = Path(app.srcdir)
    (root / "reference").mkdir(exist_ok=True)
    for rel, text in reference_pages().items():
        path = root / rel
        # unchanged pages keep their time stamp (no needless rebuilds)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)


def setup(app):
    app.connect("builder-inited", _write_reference)
