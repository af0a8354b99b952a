#!/usr/bin/env bash
# Build the fused pipeline for a Cortex-M4F/M7 (firmware/), run it on qemu's emulated
# mps2-an386 (Cortex-M4) and mps2-an500 (Cortex-M7) boards, and check its Ca and PID
# commands against the host pipeline on the same ADC codes; prints the cost table.
#
#   bash scripts/mcu.sh
#
# Needs Debian's rustc-web, rust-web-src (the compiler and library sources that
# -Zbuild-std builds core and alloc from), lld and qemu-system-arm, and the rustup
# nightly cargo. Under CI (CI=true) missing packages are installed; elsewhere the script
# says what is missing and skips. The build uses its own target directory
# (MCU_TARGET_DIR, default target-mcu/).
set -euo pipefail
cd "$(dirname "$0")/.."

need=()
for pkg in rustc-web rust-web-src lld qemu-system-arm; do
    dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
done
if [ "${#need[@]}" -gt 0 ]; then
    if [ "${CI:-}" = "true" ]; then
        echo "== installing ${need[*]}"
        apt-get install -y -q "${need[@]}" >/dev/null
    else
        echo "== mcu: skipped (missing ${need[*]}: apt-get install ${need[*]})"
        exit 0
    fi
fi
RUSTC="$(dpkg -L rustc-web | grep 'bin/rustc$' | head -n 1)"
export RUSTC RUSTC_BOOTSTRAP=1
export CARGO_TARGET_DIR="${MCU_TARGET_DIR:-$PWD/target-mcu}"
work="$(mktemp -d)"
python scripts/mcu.py vector "$work/vector.bin"
echo "== building the firmware ($("$RUSTC" --version))"
(cd firmware && SELFSENSE_MCU_VECTOR="$work/vector.bin" cargo +nightly build --release --quiet)
bin="$CARGO_TARGET_DIR/thumbv7em-none-eabihf/release/selfsense-firmware"
for m in mps2-an386:cortex-m4 mps2-an500:cortex-m7; do
    machine="${m%%:*}" cpu="${m##*:}"
    echo "== running on $machine ($cpu)"
    timeout 300 qemu-system-arm -M "$machine" -cpu "$cpu" -nographic \
        -semihosting-config enable=on,target=native -icount shift=0 \
        -kernel "$bin" >"$work/$cpu.out"
done
python scripts/mcu.py check "$work/vector.bin" "$work/cortex-m4.out" "$work/cortex-m7.out"
