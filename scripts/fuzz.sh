#!/usr/bin/env bash
# Fuzz every cargo-fuzz target of selfsense-core for a bounded time.
#
#   bash scripts/fuzz.sh [seconds-per-target] [target ...]
#
# Installs what it needs (cargo-fuzz; a nightly toolchain if one can be had, else the
# default toolchain with RUSTC_BOOTSTRAP=1), builds the targets in fuzz/
# (AddressSanitizer, release, debug assertions and overflow checks on) and runs each one on
# its committed seed corpus fuzz/corpus/<target>/ for the given time (default 300 s). New
# inputs go to a scratch corpus (FUZZ_SCRATCH, default a temporary directory) so the
# committed corpus stays as it is; a crash, a panic, a timeout (> 10 s on one input) or an
# out-of-memory (> 2 GiB) fails the script, with the input saved under
# fuzz/artifacts/<target>/. The fuzz build uses its own target directory
# (FUZZ_TARGET_DIR, default target-fuzz/ in the repository, ignored by git).
#
# FUZZ_SEED=<n> fixes libFuzzer's seed and FUZZ_RUNS=<n> bounds each target to n
# executions (the time limit stays a cap): with both, a run explores the same inputs on
# every machine, so a finding is reproducible rather than a matter of the machine's speed.
# scripts/test.sh (and so CI) runs that way; exploratory runs leave them unset (a new
# random seed each time, as long as the time allows).
#
# Reproduce a finding:  cargo +nightly fuzz run -O -a <target> fuzz/artifacts/<target>/<file>
# Grow the corpus:      FUZZ_SCRATCH=fuzz/corpus-new bash scripts/fuzz.sh 3600 and then
#                       cargo +nightly fuzz cmin -O -a <target> (see docs/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."

seconds="${1:-300}"
shift || true
all_targets=(detector solve identify calibrate control pipeline chain sim)
[ "$#" -gt 0 ] && targets=("$@") || targets=("${all_targets[@]}")

export CARGO_TERM_COLOR=never
# cargo-fuzz needs nightly features (-Z sanitizer, sancov). Use the nightly toolchain,
# installing it if we can; where no other toolchain can be fetched, the default one
# with RUSTC_BOOTSTRAP=1 (which unlocks the same features on a stable compiler).
toolchain=()
if rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
    toolchain=(+nightly)
elif command -v rustup >/dev/null && timeout 60 rustup toolchain install nightly --profile minimal >/dev/null 2>&1; then
    echo "== installed the nightly toolchain (minimal profile)"
    toolchain=(+nightly)
else
    echo "== no nightly toolchain: using $(rustc --version) with RUSTC_BOOTSTRAP=1"
    export RUSTC_BOOTSTRAP=1
fi
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$PWD/target-fuzz}"
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "== installing cargo-fuzz"
    cargo install cargo-fuzz --locked --quiet
fi
echo "== building the fuzz targets"
cargo "${toolchain[@]}" fuzz build -O -a

scratch="${FUZZ_SCRATCH:-$(mktemp -d)}"
logs="$(mktemp -d)"
failed=()
printf '%-10s %12s %10s %8s\n' target executions exec/s corpus > "$logs/summary"
for t in "${targets[@]}"; do
    mkdir -p "$scratch/$t" "fuzz/corpus/$t" "fuzz/artifacts/$t"
    echo "== fuzzing $t for ${seconds} s"
    budget=()
    [ -n "${FUZZ_SEED:-}" ] && budget+=(-seed="$FUZZ_SEED")
    [ -n "${FUZZ_RUNS:-}" ] && budget+=(-runs="$FUZZ_RUNS")
    if cargo "${toolchain[@]}" fuzz run -O -a "$t" "$scratch/$t" "fuzz/corpus/$t" -- \
        -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=8192 \
        "${budget[@]}" -print_final_stats=1 >"$logs/$t.log" 2>&1; then
        :
    else
        failed+=("$t")
        grep -E -A 12 "panicked|ERROR: libFuzzer|ERROR: AddressSanitizer|SUMMARY" "$logs/$t.log" | head -n 40 >&2 || tail -n 40 "$logs/$t.log" >&2
        echo "$t: FAILED, input saved in fuzz/artifacts/$t/" >&2
    fi
    execs=$(grep -E '^stat::number_of_executed_units' "$logs/$t.log" | awk '{print $2}' | tail -n 1)
    rate=$(grep -E '^stat::average_exec_per_sec' "$logs/$t.log" | awk '{print $2}' | tail -n 1)
    corp=$(grep -E '^#[0-9]+.*(DONE|corp:)' "$logs/$t.log" | tail -n 1 | sed -E 's/.*corp: ([0-9]+).*/\1/')
    printf '%-10s %12s %10s %8s\n' "$t" "${execs:-?}" "${rate:-?}" "${corp:-?}" >> "$logs/summary"
done
echo "== fuzz summary (${seconds} s per target; logs in $logs)"
cat "$logs/summary"
if [ "${#failed[@]}" -gt 0 ]; then
    echo "fuzzing found crashes in: ${failed[*]}" >&2
    exit 1
fi
echo "fuzz: ${#targets[@]} passed, 0 failed"
