# The cross toolchain of scripts/mcu.sh and scripts/ffi.sh, sourced by both:
#
#   source scripts/cross-env.sh && cross_env NAME PACKAGE... || exit 0
#
# checks the Debian packages (rustc-web and rust-web-src: the compiler and the library
# sources -Zbuild-std builds core and alloc from; lld; qemu-system-arm for the emulator),
# installs the missing ones under CI (apt-get, with sudo when not root) and elsewhere says
# what is missing and returns 1 (the caller skips). Then exports RUSTC (Debian's compiler:
# rustup's stays first on PATH) and RUSTC_BOOTSTRAP=1, and sets `cargo` to the command to
# run: the rustup nightly cargo if there is one, else the default cargo (RUSTC_BOOTSTRAP
# lets either take -Zbuild-std).
cross_env() {
    local name="$1" need=() pkg sudo=""
    shift
    for pkg in "$@"; do
        dpkg -s "$pkg" >/dev/null 2>&1 || need+=("$pkg")
    done
    if [ "${#need[@]}" -gt 0 ]; then
        if [ -z "${CI:-}" ]; then
            echo "== $name: skipped (missing ${need[*]}: apt-get install ${need[*]})"
            return 1
        fi
        echo "== $name: installing ${need[*]}"
        [ "$(id -u)" = 0 ] || sudo=sudo
        $sudo apt-get install -y -qq "${need[@]}" >/dev/null 2>&1 \
            || { $sudo apt-get update -qq && $sudo apt-get install -y -qq "${need[@]}" >/dev/null; }
    fi
    RUSTC="$(dpkg -L rustc-web | grep 'bin/rustc$' | head -n 1)"
    export RUSTC RUSTC_BOOTSTRAP=1
    cargo=(cargo)
    if cargo +nightly --version >/dev/null 2>&1; then
        cargo=(cargo +nightly)
    fi
}
