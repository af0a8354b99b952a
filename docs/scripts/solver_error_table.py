"""Relative error of the four capacitance solves over a parameter grid (docs/solver-errors.md).

    python docs/scripts/solver_error_table.py > /tmp/table.md

For each operating point the exact forward model gives the phasor Vm for a known Ca (with
Vnet = 12 V); each method then solves it back. Entries are the relative error of Ca, or the
status name when the method has no solution. Deterministic (the one random sample uses a
fixed seed).
"""

from __future__ import annotations

import math

import numpy as np
from selfsense import (
    METHODS,
    Circuit,
    SolveStatus,
    Supply,
    forward,
    solve_capacitance,
    solve_condition,
)
from selfsense.reference import solve as ref

VNET = 12.0

# (label, Circuit, Supply, f [Hz], Ca [F])
AUTH_C, AUTH_S = Circuit(31.1e3, 220e-12, 1.0), Supply(70.7, 6.4e9, 3000e-12)
CASES = [
    ("authors' board + firmware supply, 96 pF", AUTH_C, AUTH_S, 1e3, 96e-12),
    ("authors' board + firmware supply, 200 pF", AUTH_C, AUTH_S, 1e3, 200e-12),
    ("authors' board + firmware supply, 1259 pF", AUTH_C, AUTH_S, 1e3, 1259e-12),
    (
        "authors' board, 10 kHz sine (the seed's proposed upgrade), 500 pF",
        AUTH_C,
        AUTH_S,
        10e3,
        500e-12,
    ),
    (
        "authors' board, Rs = 10 kOhm (degraded electrodes), 500 pF",
        Circuit(31.1e3, 220e-12, 10e3),
        AUTH_S,
        1e3,
        500e-12,
    ),
    (
        "authors' board, Rs = 10 kOhm, 100 nF (Rs > Xca = 1.6 kOhm)",
        Circuit(31.1e3, 220e-12, 10e3),
        AUTH_S,
        1e3,
        100e-9,
    ),
    (
        "design notes' example (Rm 100 k, Rs 10 k, Cf 10 n, Rps 1 k, Rpp 1 G), 1 nF",
        Circuit(100e3, 220e-12, 10e3),
        Supply(1e3, 1e9, 10e-9),
        1e3,
        1e-9,
    ),
    (
        "Trek 50/12 estimate (Rps 1 k, Rpp 1 G, Cf 10 n), 500 pF",
        AUTH_C,
        Supply.trek_50_12(),
        1e3,
        500e-12,
    ),
    (
        "Rpp = abs(Zs) = 53 kOhm (bleeder comparable to Cf), 500 pF",
        AUTH_C,
        Supply(70.7, 53e3, 3000e-12),
        1e3,
        500e-12,
    ),
    (
        "Rpp = 10 MOhm, Cf = 100 pF at 1 kHz (abs(Zs) = 1.6 MOhm), 500 pF",
        AUTH_C,
        Supply(70.7, 10e6, 100e-12),
        1e3,
        500e-12,
    ),
    (
        "Rm = 1 MOhm, Ct = 1 nF, Cf = 1 uF, 10 pF at 100 kHz",
        Circuit(1e6, 1e-9, 100.0),
        Supply(10.0, 1e9, 1e-6),
        100e3,
        10e-12,
    ),
    (
        "Rm = 1 kOhm, 100 nF at 100 Hz, Rpp = 1 MOhm",
        Circuit(1e3, 220e-12, 10.0),
        Supply(100.0, 1e6, 1e-6),
        100.0,
        100e-9,
    ),
]


def cell(ca_true: float, sol) -> str:
    st = int(sol.status)
    if st != 0:
        return SolveStatus(st).name
    e = sol.ca / ca_true - 1.0
    return f"{e:+.1e}" if abs(e) < 1e-3 else f"{100 * e:+.2f} %"


def asin_chain_exact_supply(vm: complex, c: Circuit, s: Supply, f: float) -> float:
    """The corrected A1 chain *with asin and the plain law of cosines* (as the paper writes
    the triangles) but with the exact supply impedance and Xca = (Va/Ia) sin(beta): what
    `a1_exact` would be without the projection forms. Documentation only (not in the core)."""
    w = 2 * math.pi * f
    Vn, Vm, th = VNET, abs(vm), math.atan2(vm.imag, vm.real)
    Vj = math.sqrt(Vn * Vn + Vm * Vm - 2 * Vn * Vm * math.cos(th))
    psi = math.asin(min(1.0, Vn / Vj * math.sin(th)))
    zeta = math.pi / 2 - psi
    Im, It = Vm / c.rm, Vj * w * c.ct
    Ia = math.sqrt(Im * Im + It * It - 2 * Im * It * math.cos(zeta))
    chi = math.asin(min(1.0, It / Ia * math.sin(zeta)))
    alpha = math.pi / 2 - zeta - chi
    z = ref.supply_impedance(s.rps, s.rpp, s.cf, f)
    Vo, rho = Ia * abs(z), -math.atan2(z.imag, z.real)
    eta = rho - alpha
    Va = math.sqrt(Vj * Vj + Vo * Vo - 2 * Vj * Vo * math.cos(eta))
    beta = alpha - math.asin(max(-1.0, min(1.0, Vo / Va * math.sin(eta))))
    return 1.0 / (w * (Va / Ia) * math.sin(beta))


def main() -> None:
    print("| operating point | kappa | " + " | ".join(f"`{m}`" for m in METHODS) + " |")
    print("| --- | ---: | " + " | ".join("---:" for _ in METHODS) + " |")
    for label, c, s, f, ca in CASES:
        vm = complex(forward(ca, c, s, f, VNET).vm)
        kappa = float(solve_condition(ca, c, s, f))
        cells = []
        for m in METHODS:
            sol = solve_capacitance(VNET, np.array([vm]), c, s, f, method=m, full=True)
            cells.append(
                cell(
                    ca,
                    type(sol)(
                        *(
                            float(x[0]) if i < 4 else int(x[0])
                            for i, x in enumerate(
                                (sol.ca, sol.rs, sol.rp, sol.tan_delta, sol.status)
                            )
                        )
                    ),
                )
            )
        print(f"| {label} | {kappa:.1f} | " + " | ".join(cells) + " |")

    # Why a1_exact uses projections: the same chain with asin and the plain law of cosines.
    print(
        "\nThe corrected chain with the exact supply, written with `asin` and the plain law of"
        " cosines (documentation-only variant) against `a1_exact` (projections), same rows:\n"
    )
    print("| operating point | asin-chain error | `a1_exact` error |")
    print("| --- | ---: | ---: |")
    for label, c, s, f, ca in CASES:
        vm = complex(forward(ca, c, s, f, VNET).vm)
        e1 = asin_chain_exact_supply(vm, c, s, f) / ca - 1
        e2 = solve_capacitance(VNET, vm, c, s, f, method="a1_exact") / ca - 1
        print(f"| {label} | {e1:+.1e} | {e2:+.1e} |")

    # The same comparison over the whole random parameter ranges, where 1e-9 is reachable (kappa <= 1e5).
    rng = np.random.default_rng(2026)
    lu = lambda lo, hi: math.exp(rng.uniform(math.log(lo), math.log(hi)))  # noqa: E731
    n_ok = 0
    worst = {"asin": 0.0, "a1_exact": 0.0}
    over = {"asin": 0, "a1_exact": 0}
    for _ in range(2000):
        c = Circuit(lu(1e3, 1e7), lu(22e-12, 2.2e-9), rng.uniform(0, 1e5))
        s = Supply(rng.uniform(0, 1e4), lu(1e6, 1e11), lu(100e-12, 1e-6))
        f, ca = lu(100, 1e5), lu(10e-12, 100e-9)
        if float(solve_condition(ca, c, s, f)) > 1e5:
            continue
        n_ok += 1
        vm = complex(forward(ca, c, s, f, VNET).vm)
        for k, v in (
            ("asin", asin_chain_exact_supply(vm, c, s, f)),
            ("a1_exact", solve_capacitance(VNET, vm, c, s, f, method="a1_exact")),
        ):
            e = abs(v / ca - 1) if math.isfinite(v) else math.inf
            worst[k] = max(worst[k], e)
            over[k] += e > 1e-9
    print(
        f"\nOver {n_ok} draws of the parameter ranges with kappa <= 1e5 (seed 2026): the asin chain"
        f" is more than 1e-9 off in {over['asin']} draws (worst {worst['asin']:.1e}), `a1_exact` in"
        f" {over['a1_exact']} (worst {worst['a1_exact']:.1e})."
    )

    # A1-10/14 error against the bleeder/filter ratio: the authors' board and firmware Rps, Cf.
    print(
        "\n`a1` (the authors' corrected chain) against Rpp / abs(Rps + 1/(j w Cf)), authors' board,"
        " Rps = 70.7 Ohm, Cf = 3000 pF, f = 1 kHz, Ca = 500 pF:\n"
    )
    print("| Rpp / abs(Zs) | `a1` error | `a1_exact` error |")
    print("| ---: | ---: | ---: |")
    w = 2 * math.pi * 1e3
    zs = abs(complex(70.7, -1 / (w * 3000e-12)))
    for ratio in (1e4, 1e2, 10.0, 3.0, 1.0, 0.3, 0.1, 0.03, 0.01):
        s = Supply(70.7, ratio * zs, 3000e-12)
        vm = forward(500e-12, AUTH_C, s, 1e3, VNET).vm
        a1 = solve_capacitance(VNET, vm, AUTH_C, s, 1e3, method="a1")
        ex = solve_capacitance(VNET, vm, AUTH_C, s, 1e3, method="a1_exact")
        print(f"| {ratio:g} | {100 * (a1 / 500e-12 - 1):+.2f} % | {ex / 500e-12 - 1:+.1e} |")
    # Fine sweep for the largest error of the approximation, for three filter capacitors:
    # the error scales with |Zsup| against the transducer's reactance.
    print(
        "\nLargest `a1` error over Rpp/abs(Zs) in [1e-3, 1e3] (601 log-spaced points), same board:\n"
    )
    print("| Cf | abs(Zs) | largest `a1` error | at Rpp/abs(Zs) |")
    print("| ---: | ---: | ---: | ---: |")
    ratios = np.logspace(-3, 3, 601)
    for cf in (3000e-12, 500e-12, 100e-12):
        zs = abs(complex(70.7, -1 / (w * cf)))
        errs = []
        for ratio in ratios:
            s = Supply(70.7, ratio * zs, cf)
            vm = forward(500e-12, AUTH_C, s, 1e3, VNET).vm
            errs.append(solve_capacitance(VNET, vm, AUTH_C, s, 1e3, method="a1") / 500e-12 - 1)
        errs = np.array(errs)
        i = int(np.nanargmax(np.abs(errs)))
        print(
            f"| {cf * 1e12:g} pF | {zs / 1e3:.1f} kOhm | {100 * errs[i]:+.1f} % | {ratios[i]:.3g} |"
        )


if __name__ == "__main__":
    main()
