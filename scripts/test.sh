#!/usr/bin/env bash
# Run every test of the project, Rust and Python, from a fresh clone.
# Installs what it needs itself: ngspice (Debian package, for the simulator cross-check),
# the package (building the Rust extension with maturin), the Python test dependencies,
# and under CI the cross toolchain and qemu of the microcontroller run (scripts/mcu.sh).
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v ngspice >/dev/null; then
    if command -v apt-get >/dev/null && [ "$(id -u)" = 0 ]; then
        apt-get update -qq && apt-get install -y -qq ngspice
    elif command -v apt-get >/dev/null && command -v sudo >/dev/null; then
        sudo apt-get update -qq && sudo apt-get install -y -qq ngspice
    fi
fi
if ! command -v ngspice >/dev/null; then
    if [ -n "${CI:-}" ]; then
        echo "ngspice could not be installed: the simulator cross-check needs it" >&2
        exit 1
    fi
    echo "note: ngspice not found; tests/test_sim_ngspice.py will be skipped" >&2
fi

export CARGO_TERM_COLOR=never
python -m pip install --quiet --disable-pip-version-check -e ".[test,docs]"

# --- gates: the shape stays because the build says so
echo "== gates: cargo fmt, clippy (-D warnings), ruff, mypy, stubtest"
# rustfmt and clippy come with the toolchain's default profile; add them where they do not
if ! cargo fmt --version >/dev/null 2>&1 || ! cargo clippy --version >/dev/null 2>&1; then
    rustup component add rustfmt clippy
fi
cargo fmt --all --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
cargo clippy -p selfsense-core --all-targets --features parallel --quiet -- -D warnings
cargo clippy -p selfsense-core --no-default-features --quiet -- -D warnings
python -m ruff check --quiet .
python -m ruff format --check --quiet .
python -m mypy
# stubtest imports the installed package: run it outside the source tree
(cd "$(mktemp -d)" && python -m mypy.stubtest selfsense._core)
# --- end gates

echo "== cargo test (selfsense-core, selfsense-ffi)"
cargo test -p selfsense-core --features parallel --quiet
cargo test -p selfsense-ffi --quiet
echo "== no_std build of selfsense-core (std and alloc off, then alloc only)"
cargo build -p selfsense-core --no-default-features --quiet
cargo build -p selfsense-core --no-default-features --features alloc --quiet

# --- fuzz: a bounded, reproducible cargo-fuzz run of every core target on its
# committed corpus (fixed seed, SELFSENSE_FUZZ_RUNS executions per target; the
# SELFSENSE_FUZZ_SECONDS cap is far above what they take, so every machine runs them all;
# 0 seconds skips); any crash, panic or broken contract fails the run.
# `bash scripts/fuzz.sh 300` explores longer with a random seed (docs/reliability.md).
if [ "${SELFSENSE_FUZZ_SECONDS:-90}" != 0 ]; then
    echo "== fuzz (cargo-fuzz, seed 1, ${SELFSENSE_FUZZ_RUNS:-20000} runs per target)"
    FUZZ_SEED=1 FUZZ_RUNS="${SELFSENSE_FUZZ_RUNS:-20000}" \
        bash scripts/fuzz.sh "${SELFSENSE_FUZZ_SECONDS:-90}"
fi
# --- end fuzz

# --- the core on a microcontroller: the firmware built for Cortex-M4F and M7, run on
# qemu's emulated boards and checked against the host (docs/mcu.md); installs Debian's
# cross toolchain and qemu under CI, says what is missing and skips elsewhere
bash scripts/mcu.sh
# --- end mcu

echo "== the manual (Sphinx, warnings as errors)"
bash scripts/docs.sh

echo "== pytest (all of it: -m \"\" includes the tests marked slow)"
python -m pytest -q -m "" "$@"
