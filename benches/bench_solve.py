"""Throughput of the capacitance solves: Rust core (through the binding) against numpy
implementations of the same formulas, in the same run, on float64/complex128 arrays.

    python benches/bench_solve.py [--n 2000000] [--repeat 7]

Prints a Markdown table (M solves/s, best of --repeat) and the largest relative
difference between the Rust and numpy results (correctness is checked in the benchmark).
The Rust path is single-threaded; numpy's elementwise ufuncs are single-threaded too.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
from selfsense import Circuit, Supply, forward, solve_capacitance
from selfsense.reference import solve as ref


def numpy_phasor(vnet, vm, c, s, f):
    w = 2 * np.pi * f
    zsup = ref.supply_impedance(s.rps, s.rpp, s.cf, f)
    im = vm / c.rm
    vj = vnet - vm
    ia = im - (1j * w * c.ct) * vj
    va = vj - ia * zsup
    ca = (ia.real**2 + ia.imag**2) / (-w * (va * ia.conj()).imag)
    return np.where(ca > 0, ca, np.nan)


def numpy_a1_exact(vnet, vm, c, s, f):
    w = 2 * np.pi * f
    zsup = ref.supply_impedance(s.rps, s.rpp, s.cf, f)
    mag = abs(zsup)
    c_rho, s_rho = zsup.real / mag, -zsup.imag / mag
    vn, vmm = np.abs(vnet), np.abs(vm)
    p = vm * np.conj(vnet)
    k = 1.0 / (vn * vmm)
    c_th, s_th = p.real * k, p.imag * k
    x, y = vn * s_th, vn * c_th - vmm
    vj = np.sqrt(x * x + y * y)
    c_ze, s_ze = x / vj, y / vj
    im, it = vmm / c.rm, vj * (w * c.ct)
    pp, qq = im - it * c_ze, it * s_ze
    ia = np.sqrt(pp * pp + qq * qq)
    c_chi, s_chi = pp / ia, qq / ia
    c_al = s_ze * c_chi + c_ze * s_chi
    s_al = c_ze * c_chi - s_ze * s_chi
    vo = ia * mag
    c_et = c_rho * c_al + s_rho * s_al
    s_et = s_rho * c_al - c_rho * s_al
    r, s_ = vj - vo * c_et, vo * s_et
    xca = (s_al * r - c_al * s_) / ia
    ca = 1.0 / (w * xca)
    return np.where(ca > 0, ca, np.nan)


def best(fn, repeat):
    """Best wall time and best CPU time (this thread) over ``repeat`` calls, and the output.

    On a machine shared with other processes the wall time includes time the thread was
    descheduled; the CPU time does not (it is the one-core figure under time-slicing).
    """
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = time.thread_time(), time.perf_counter()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    return min(wall), min(cpu), out


def machine():
    cpu = platform.processor() or "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, numpy {np.__version__}"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=2_000_000, help="elements per solve call")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    c, s, f = Circuit.authors_board(), Supply.authors_firmware(), 1e3
    rng = np.random.default_rng(0)
    ca_true = rng.uniform(100e-12, 1.1e-9, args.n)
    vnet = np.complex128(12.0)
    vm = forward(ca_true, c, s, f, vnet).vm
    vnet_arr = np.full(args.n, vnet)
    print(f"machine: {machine()}")
    print(f"load average before: {os.getloadavg()}")
    print(
        f"n = {args.n} elements, best of {args.repeat}; scalar vnet for Rust (broadcast), array vnet for numpy\n"
    )
    print(
        "| method | implementation | M solves/s (wall) | M solves/s (CPU time) | ns/solve (wall) | max rel. error vs true Ca |"
    )
    print("| --- | --- | ---: | ---: | ---: | ---: |")
    for method, np_fn in (("phasor", numpy_phasor), ("a1_exact", numpy_a1_exact)):
        rows = [
            (
                "Rust core (selfsense)",
                lambda m=method: solve_capacitance(vnet, vm, c, s, f, method=m),
            ),
            ("numpy, same formula", lambda g=np_fn: g(vnet_arr, vm, c, s, f)),
        ]
        for label, fn in rows:
            t, tc, out = best(fn, args.repeat)
            err = float(np.nanmax(np.abs(out / ca_true - 1)))
            print(
                f"| {method} | {label} | {args.n / t / 1e6:.1f} | {args.n / tc / 1e6:.1f} | {t / args.n * 1e9:.2f} | {err:.1e} |"
            )
    for method in ("a1", "a1_printed"):
        t, tc, out = best(
            lambda m=method: solve_capacitance(vnet, vm, c, s, f, method=m),
            max(1, args.repeat // 3),
        )
        ok = np.isfinite(out)
        err = (
            f"{float(np.max(np.abs(out[ok] / ca_true[ok] - 1))):.1e}"
            if ok.any()
            else "no solution (NaN)"
        )
        print(
            f"| {method} | Rust core (selfsense) | {args.n / t / 1e6:.1f} | {args.n / tc / 1e6:.1f} | {t / args.n * 1e9:.2f} | {err} |"
        )
    k = 2000
    t0 = time.perf_counter()
    ref.solve([12.0] * k, list(vm[:k]), c.rm, c.ct, c.rs, s.rps, s.rpp, s.cf, f, method="phasor")
    t = time.perf_counter() - t0
    print(
        f"| phasor | pure-Python reference ({k} elements) | {k / t / 1e6:.3f} | - | {t / k * 1e9:.0f} | - |"
    )
    print(f"\nload average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
