#!/usr/bin/env bash
# Build the fused pipeline for a Cortex-M4F/M7 (firmware/), run it on qemu's emulated
# mps2-an386 (Cortex-M4) and mps2-an500 (Cortex-M7) boards, and check its Ca and PID
# commands against the host pipeline on the same ADC codes; prints the cost table.
#
#   bash scripts/mcu.sh
#
# Needs Debian's rustc-web, rust-web-src, lld and qemu-system-arm (scripts/cross-env.sh:
# under CI missing packages are installed; elsewhere the script says what is missing and
# skips). The build uses its own target directory
# (MCU_TARGET_DIR, default target-mcu/); MCU_JSON names a file for the
# results as JSON; SELFSENSE_MCU_BLOCK sets the frames per process call (default 1001).
set -euo pipefail
cd "$(dirname "$0")/.."

source scripts/cross-env.sh
cross_env mcu rustc-web rust-web-src lld qemu-system-arm || exit 0
export CARGO_TARGET_DIR="${MCU_TARGET_DIR:-$PWD/target-mcu}"
work="$(mktemp -d)"
python scripts/mcu.py vector "$work/vector.bin"
build() {  # build <dir> [rustflags beyond firmware/.cargo/config.toml's]: one core's firmware
    (cd firmware && SELFSENSE_MCU_VECTOR="$work/vector.bin" CARGO_TARGET_DIR="$1" \
        CARGO_TARGET_THUMBV7EM_NONE_EABIHF_RUSTFLAGS="${2:-}" \
        "${cargo[@]}" build --release --quiet)
}
echo "== building the firmware ($("$RUSTC" --version)): Cortex-M4F, and Cortex-M7 with its double-precision FPU"
build "$CARGO_TARGET_DIR/m4"
build "$CARGO_TARGET_DIR/m7" "-C target-cpu=cortex-m7"
m4="$CARGO_TARGET_DIR/m4/thumbv7em-none-eabihf/release/selfsense-firmware"
m7="$CARGO_TARGET_DIR/m7/thumbv7em-none-eabihf/release/selfsense-firmware"
qemu() {  # qemu <machine> <cpu> <elf> [options]
    timeout 600 qemu-system-arm -M "$1" -cpu "$2" -nographic \
        -semihosting-config enable=on,target=native -icount shift=0 \
        -monitor none -kernel "$3" "${@:4}"
}
# the M4 run streams its records on UART0 to a TCP socket that qemu serves (and waits
# for) on 127.0.0.1; `selfsense estimate --serial socket://...` reads them as a host
# reads a board
port="$(python -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])')"
echo "== running on mps2-an386 (cortex-m4), records on UART0 to 127.0.0.1:$port"
qemu mps2-an386 cortex-m4 "$m4" -serial "tcp:127.0.0.1:$port,server=on,wait=on" \
    >"$work/cortex-m4.out" &
qpid=$!
# until qemu listens (a test connection would be the client it waits for)
for _ in $(seq 100); do
    grep -qi "^ *[0-9]*: 0100007F:$(printf '%04X' "$port") 00000000:0000 0A" /proc/net/tcp && break
    sleep 0.1
done
python -m selfsense.cli estimate --serial "socket://127.0.0.1:$port" --board seed --quiet \
    --wait 60 --max-seconds 600 -o "$work/serial.npz" --json "$work/serial.json"
wait "$qpid"
echo "== running on mps2-an500 (cortex-m7)"
qemu mps2-an500 cortex-m7 "$m7" -serial null >"$work/cortex-m7.out"
python scripts/mcu.py check "$work/vector.bin" "$m4" "$work/cortex-m4.out" "$m7" \
    "$work/cortex-m7.out" --serial "$work/serial.npz" --json "${MCU_JSON:-$work/mcu.json}"
# the C ABI's staticlib for the same target, as a Teensyduino sketch links it (docs/c-abi.md)
bash scripts/ffi.sh
