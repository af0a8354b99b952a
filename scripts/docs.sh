#!/usr/bin/env bash
# Build the manual (Sphinx: docs/conf.py) into docs/_build/html, warnings as errors: a
# broken link between pages, a docstring that does not render, a page outside the table
# of contents all fail the build. The API reference is generated from the installed
# package while it builds (docs/reference*, not committed).
#
#   pip install -e ".[docs]" && bash scripts/docs.sh
set -euo pipefail
cd "$(dirname "$0")/.."
python -m sphinx -W --keep-going -q -b html docs docs/_build/html
echo "docs: docs/_build/html/index.html"
