#!/usr/bin/env bash
# Run every test of the project, Rust and Python, from a fresh clone.
# Installs what it needs itself: the package (building the Rust extension with maturin)
# and the Python test dependencies.
set -euo pipefail
cd "$(dirname "$0")/.."

export CARGO_TERM_COLOR=never
python -m pip install --quiet --disable-pip-version-check -e ".[test]"

echo "== cargo test (selfsense-core)"
cargo test -p selfsense-core --features parallel --quiet
echo "== no_std build of selfsense-core (std and alloc off, then alloc only)"
cargo build -p selfsense-core --no-default-features --quiet
cargo build -p selfsense-core --no-default-features --features alloc --quiet

echo "== pytest"
python -m pytest -q "$@"
