#!/usr/bin/env bash
# Cross-build the C ABI staticlib (crates/selfsense-ffi) for a Cortex-M4F/M7 (Teensy 3.6,
# Teensy 4.x: thumbv7em-none-eabihf) with its bare-metal runtime (heap on the C library's
# malloc/free, panics call abort()), and measure what it adds to a firmware: the ss_*
# functions linked alone with --gc-sections. Prints one line; exits non-zero on failure.
#
#   bash scripts/ffi.sh                   # the target's baseline CPU (single-precision FPU)
#   FFI_CPU=cortex-m7 bash scripts/ffi.sh # Teensy 4.x: double-precision FPU instructions
#
# Needs Debian's rustc-web, rust-web-src and lld (scripts/cross-env.sh: installed under
# CI, elsewhere the build says what is missing and skips). Output: $FFI_TARGET_DIR (default target-ffi-mcu/, with
# -$FFI_CPU appended when set)/thumbv7em-none-eabihf/release/libselfsense_ffi.a.
set -euo pipefail
cd "$(dirname "$0")/.."

target=thumbv7em-none-eabihf
source scripts/cross-env.sh
cross_env ffi rustc-web rust-web-src lld || exit 0
dir="${FFI_TARGET_DIR:-$PWD/target-ffi-mcu}"
if [ -n "${FFI_CPU:-}" ]; then
    dir="$dir-$FFI_CPU"
    export RUSTFLAGS="${RUSTFLAGS:-} -C target-cpu=$FFI_CPU"
fi
export CARGO_TARGET_DIR="$dir"
# one object for the whole library: smaller archive, no unused core code left behind
export CARGO_PROFILE_RELEASE_LTO=fat CARGO_PROFILE_RELEASE_CODEGEN_UNITS=1
log="$(mktemp)"
# the crate declares only its rlib: the staticlib is asked for here
if ! (cd crates/selfsense-ffi && "${cargo[@]}" rustc --release --lib --crate-type staticlib \
    --target "$target" -Zbuild-std=core,alloc --features runtime) >"$log" 2>&1; then
    echo "ffi: cross build FAILED: $(grep -m1 -E '^error' "$log" || tail -n 1 "$log") (log: $log)"
    exit 1
fi
lib="$dir/$target/release/libselfsense_ffi.a"
# every function of the header kept, the C library's malloc/free/realloc/abort left open
syms=(abi_version config_default pipeline_new pipeline_free pipeline_process_i16
    pipeline_outputs_for pipeline_set_setpoint pipeline_last pipeline_reset
    pipeline_last_error status_message)
undef=()
for s in "${syms[@]}"; do undef+=(-u "ss_$s"); done
lld="$(command -v ld.lld || command -v rust-lld || true)"
elf="$(mktemp)"
if [ -z "$lld" ] || ! "$lld" -m armelf --gc-sections --entry=0 --unresolved-symbols=ignore-all \
    "${undef[@]}" -o "$elf" "$lib" >>"$log" 2>&1; then
    echo "ffi: measuring link FAILED (log: $log)"
    exit 1
fi
# allocated sections by kind: code (AX), read-only data (A), data (WA), bss (NOBITS)
read -r text rodata data bss < <(readelf -SW "$elf" | awk '
    function hex(s,    i, v) {
        v = 0
        for (i = 1; i <= length(s); i++) v = 16 * v + index("0123456789abcdef", substr(s, i, 1)) - 1
        return v
    }
    /^ *\[ *[0-9]+\]/ {
        sub(/^ *\[ *[0-9]+\] */, "")
        type = $2; size = hex($5); flags = $7
        if (flags !~ /A/) next
        if (type == "NOBITS") b += size
        else if (flags ~ /X/) t += size
        else if (flags ~ /W/) d += size
        else r += size
    }
    END { printf "%d %d %d %d\n", t, r, d, b }')
undefined="$(readelf -sW "$elf" | awk '$7 == "UND" && $8 != "" { print $8 }' | sort -u | tr '\n' ' ')"
rm -f "$elf" "$log"
echo "ffi: $lib ($target${FFI_CPU:+, $FFI_CPU}): $(stat -c %s "$lib") B archive;" \
    "the ${#syms[@]} ss_* functions link to $((text + rodata + data)) B flash" \
    "(.text $text, .rodata $rodata, .data $data) and $((data + bss)) B static RAM;" \
    "left to the C runtime: ${undefined% }"
