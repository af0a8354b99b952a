"""Draw docs/figures/transducers.png: the transducer models at the seed's operating points.

Run from the repository root::

    python docs/scripts/transducer_figure.py

Panels: (a) DEA capacitance change against voltage; (b) Peano-HASEL quasi-static
capacitance and contraction against voltage under 0, 20 and 200 g; (c) force-stroke curves
(Kellaris closed form and the self-consistent model); (d) 0.5 Hz and 3 Hz drives at 200 g:
true displacement against the displacement a static calibration reads from the capacitance;
(e) open-loop steps of the arm between the seed's 4, 16 and 24 mm references; (f) charge
retention under the seed's Fig. 5 trapezoid.
"""

from __future__ import annotations

import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from selfsense.transducers import (  # noqa: E402
    CircularDea,
    HaselArm,
    PeanoHasel,
    PeanoHaselParams,
    weight,
)

OUT = pathlib.Path(__file__).resolve().parents[1] / "figures" / "transducers.png"


def main() -> None:
    fig, ax = plt.subplots(3, 2, figsize=(11, 11.5))
    (a, b), (c, d), (e, f) = ax

    # (a) DEA
    dea = CircularDea()
    v = np.linspace(0, 4400, 200)
    lr = dea.radial_stretch(v)
    a.plot(v / 1e3, dea.capacitance(v) / dea.c0 - 1, label=r"$\Delta C/C_0$ (model)")
    a.plot(v / 1e3, lr**4 - 1, "k:", label=r"$\lambda_r^4-1$")
    a.set(
        xlabel="voltage (kV)",
        ylabel=r"$\Delta C/C_0$",
        title=f"(a) circular DEA, VHB 4910, C0 = {dea.c0 * 1e12:.1f} pF",
    )
    a.legend()

    # (b) Peano quasi-static
    act = PeanoHasel()
    v = np.linspace(0, 8000, 400)
    b2 = b.twinx()
    for m, ls in [(0.0, "-"), (0.02, "--"), (0.2, "-.")]:
        qs = act.quasi_static(v, weight(m))
        b.plot(v / 1e3, qs.capacitance * 1e9, "C0" + ls, label=f"C, {m * 1e3:.0f} g")
        b2.plot(v / 1e3, qs.displacement * 1e3, "C1" + ls, label=f"contraction, {m * 1e3:.0f} g")
    b.set(
        xlabel="voltage (kV)",
        ylabel="capacitance (nF)",
        title="(b) Peano-HASEL, 8 pouches, quasi-static",
    )
    b2.set_ylabel("contraction (mm)")
    b.legend(loc="upper left", fontsize=8)
    b2.legend(loc="lower right", fontsize=8)

    # (c) force-stroke
    kel = PeanoHasel(PeanoHaselParams(unzipped_in_force=False))
    d_ = np.linspace(0, act.stroke, 300)
    for kv, col in [(2, "C0"), (4, "C1"), (6, "C2")]:
        c.plot(
            d_ * 1e3,
            kel.force_stroke(kv * 1e3, d_),
            col + ":",
            label=f"{kv} kV, Kellaris closed form",
        )
        c.plot(d_ * 1e3, act.force_stroke(kv * 1e3, d_), col, label=f"{kv} kV, with open-gap C")
    c.axhline(weight(0.2), color="k", lw=0.8)
    c.text(act.stroke * 1e3 * 0.6, weight(0.2) * 1.1, "200 g")
    c.set(
        xlabel="contraction (mm)",
        ylabel="force (N)",
        yscale="log",
        ylim=(0.05, 20),
        title="(c) force-stroke curves",
    )
    c.legend(fontsize=7)

    # (d) dynamics at 0.5 Hz and 3 Hz: true vs capacitance-estimated displacement
    al = np.linspace(act.alpha0, act.alpha_max, 4000)
    ctab, ytab = act.capacitance_at(al), act.displacement_at(al)
    for fdrive, off in [(0.5, 0.0), (3.0, 2.2)]:
        t = np.arange(0, 2.0 / fdrive, 1 / 4000)
        vv = 3500 + 2500 * np.sin(2 * np.pi * fdrive * t)
        r = act.simulate(t, vv, weight(0.2))
        ph = fdrive * t
        d.plot(ph + off, r.displacement * 1e3, "C0", label="true" if off == 0 else None)
        d.plot(
            ph + off,
            np.interp(r.capacitance, ctab, ytab) * 1e3,
            "C3--",
            label="from C (static map)" if off == 0 else None,
        )
        d.plot(
            ph + off,
            act.displacement(vv, weight(0.2)) * 1e3,
            "k:",
            lw=0.8,
            label="quasi-static" if off == 0 else None,
        )
        d.text(off + 0.6, 8.0, f"{fdrive:g} Hz")
    d.set(
        xlabel="cycles (0.5 Hz, then 3 Hz)",
        ylabel="contraction (mm)",
        ylim=(-0.3, 8.8),
        title="(d) 3.5 ± 2.5 kV at 200 g",
    )
    d.legend(fontsize=8, loc="lower center")

    # (e) arm open loop
    arm = HaselArm()
    w = weight(0.02)
    v4, v16, v24 = arm.voltage_for_displacement([4e-3, 16e-3, 24e-3], w)
    t = np.arange(0, 8, 1e-3)
    vv = np.select([t < 2, t < 4, t < 6], [v16, v24, v16], v4)
    r = arm.simulate(t, vv, w, state=arm.initial_state(v4, w))
    e.plot(t, r.displacement * 1e3, label="load rise")
    e.plot(t, np.select([t < 2, t < 4, t < 6], [16, 24, 16], 4), "k:", label="quasi-static target")
    e2 = e.twinx()
    e2.plot(t, vv / 1e3, "C2", lw=0.8)
    e2.set_ylabel("voltage (kV)", color="C2")
    e.set(
        xlabel="time (s)",
        ylabel="rise of load (mm)",
        title="(e) two-HASEL arm, 20 g, open-loop steps",
    )
    e.legend(fontsize=8, loc="upper right")

    # (f) charge retention (seed Fig. 5)
    ret = PeanoHasel(
        PeanoHaselParams(
            retention_gain=0.35,
            retention_time=40.0,
            damping_activation=1.0,
            damping_relaxation=2.5,
            max_step=1e-3,
        )
    )
    period = 20.0
    t = np.arange(0, 5 * period, 5e-3)
    vv = np.interp(t % period, [0, 10, 14, 18, 20], [0, 5500, 5500, 0, 0])
    r = ret.simulate(t, vv, weight(0.02), state=ret.initial_state(0.0, weight(0.02)))
    f.plot(t, r.capacitance * 1e9, label="capacitance")
    f2 = f.twinx()
    f2.plot(t, vv / 1e3, "C2", lw=0.8)
    f2.set_ylabel("voltage (kV)", color="C2")
    f.set(
        xlabel="time (s)",
        ylabel="capacitance (nF)",
        xlim=(60, 100),
        title="(f) charge retention (gain 0.35, 40 s), 20 g",
    )
    f.legend(fontsize=8, loc="upper left")

    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
