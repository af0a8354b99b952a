"""The hand-written stub ``_core.pyi`` and the extension agree on names and members."""

from __future__ import annotations

import ast
import importlib.util
import inspect
import os
import subprocess
import sys
from pathlib import Path

import pytest
import selfsense._core as core

STUB = Path(importlib.util.find_spec("selfsense").submodule_search_locations[0]) / "_core.pyi"


def _stub_members():
    tree = ast.parse(STUB.read_text())
    top, classes = set(), {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            classes[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)} | {
                n.target.id
                for n in node.body
                if isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name)
            }
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.ImportFrom):  # re-exports: ``from m import X as X``
            top |= {a.asname for a in node.names if a.asname == a.name}
    return top, classes


def test_every_public_extension_name_is_in_the_stub_and_back():
    top, classes = _stub_members()
    runtime = {n for n in dir(core) if not n.startswith("_")} | {"__version__"}
    stub = {n for n in top if not n.startswith("_") or n == "__version__"}
    assert runtime == stub


def test_every_class_member_is_in_the_stub_and_back():
    _, classes = _stub_members()
    for name, members in classes.items():
        cls = getattr(core, name)
        if issubclass(cls, BaseException):
            continue
        runtime = {m for m, _ in inspect.getmembers(cls) if not m.startswith("_")}
        assert runtime == {m for m in members if not m.startswith("_")}, name


@pytest.mark.slow
def test_stubtest_agrees_with_the_extension():
    """``mypy.stubtest`` checks every signature of the stub against the extension."""
    pytest.importorskip("mypy.stubtest")
    root = STUB.parents[1]  # the directory holding the selfsense package
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(root), os.environ.get("PYTHONPATH", "")]),
    }
    allow = Path(__file__).resolve().parents[1] / "stubtest-allowlist.txt"
    args = [sys.executable, "-m", "mypy.stubtest", "selfsense._core"]
    if allow.exists():
        args += ["--allowlist", str(allow)]
    r = subprocess.run(args, capture_output=True, text=True, env=env, cwd=root, timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
