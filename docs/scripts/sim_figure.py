"""Figure of simulated waveforms: docs/figures/sim_waveforms.png.

Seed board (40 kHz ADC, 12 V / 1 kHz sensing sine, 12-bit chain), Trek 50/12-like supply
driven by a 0.5 s trapezoid 0 → 3 kV (0.1 s ramps) with the Trek noise preset (ripple
off), and a
transducer whose capacitance follows the drive quasi-statically, Ca = 200 pF ·
(1 + 0.8·(vhv / 3 kV)²). Panels: HV and Ca; Vm (sensing sine plus the HV-coupled
low-frequency part) with a zoom at a ramp; the two ADC channels (codes); Ca recovered by
the detector (Hann, 10 cycles) → chain de-embedding → solve_capacitance against the truth.

Run: ``python docs/scripts/sim_figure.py`` (about 5 s).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from selfsense import sim

OUT = Path(__file__).resolve().parents[1] / "figures" / "sim_waveforms.png"


def main() -> None:
    noise = sim.trek_noise(seed=1)
    # no 40 kHz ripple here: at a 40 kHz ADC it aliases onto DC, which is right but makes
    # the recorded internals (sampled at the ADC instants) hard to read
    noise.ripple = ()
    cfg = sim.seed_board(supply=sim.trek(), noise=noise)
    drive = sim.waveforms.trapezoid(
        0.0, 3000.0 / 5000.0, period=1.0, rise=0.1, hold=0.3, fall=0.1, delay=0.1
    )
    # Ca follows the *commanded* HV (a quasi-static actuator); the simulator gives the real vhv

    def ca(t):
        return 200e-12 * (1 + 0.8 * (drive(t) * 5000.0 / 3000.0) ** 2)

    run = sim.simulate(cfg, 1.0, ca=ca, command=drive, record=True)
    t = run.t
    r = sim.round_trip(cfg, 1.0, ca=ca, command=drive, window_length=400, window="hann")
    rr = sim.round_trip(cfg, 1.0, ca=ca, command=drive, window_length=400, window="rect")

    fig, ax = plt.subplots(5, 1, figsize=(9, 12), constrained_layout=True)
    a = ax[0]
    a.plot(t, run.internals["vhv"] / 1e3, color="C3")
    a.set_ylabel("vhv (kV)", color="C3")
    b = a.twinx()
    b.plot(t, run.internals["ca"] * 1e12, color="C0")
    b.set_ylabel("Ca (pF)", color="C0")
    a.set_title("Trek-like supply, trapezoid 0 → 3 kV; transducer Ca(vhv)")
    ax[1].plot(t, run.internals["vm"], lw=0.3)
    ax[1].set_ylabel("Vm = vg − vj (V)")
    ax[1].set_title("Vm: 1 kHz sensing signal plus the HV-coupled current d(Ca·v)/dt through Rm")
    sel = (t > 0.14) & (t < 0.16)
    ax[2].plot(t[sel] * 1e3, run.internals["vm"][sel], label="Vm")
    ax[2].plot(t[sel] * 1e3, run.internals["vj"][sel] / 10, label="vj / 10")
    ax[2].set_xlabel("t (ms)")
    ax[2].set_ylabel("V")
    ax[2].legend(loc="upper right")
    ax[2].set_title("zoom during the up-ramp")
    ax[3].plot(t[sel] * 1e3, run.codes[sel, 0], ".", ms=2, label="ch 0: Vnet chain (codes)")
    ax[3].plot(t[sel] * 1e3, run.codes[sel, 1], ".", ms=2, label="ch 1: Vm chain (codes)")
    ax[3].set_xlabel("t (ms)")
    ax[3].set_ylabel("ADC code (12 bit)")
    ax[3].legend(loc="upper right")
    ax[4].plot(r.t, r.ca_true * 1e12, "k", lw=1, label="true Ca")
    ax[4].plot(rr.t, rr.ca_est * 1e12, ".", ms=3, color="C1", label="solve, rectangular window")
    ax[4].plot(r.t, r.ca_est * 1e12, ".", ms=3, color="C2", label="solve, Hann window")
    ax[4].set_xlabel("t (s)")
    ax[4].set_ylabel("Ca (pF)")
    ax[4].legend(loc="upper right")
    ax[4].set_title(
        "round trip: ADC codes → PhaseDetector (400 samples) → de-embedding → solve_capacitance"
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    e_h = np.nanmax(np.abs(r.relative_error))
    e_r = np.nanmax(np.abs(rr.relative_error))
    print(f"wrote {OUT}; max |dCa/Ca|: hann {e_h:.2e}, rect {e_r:.2e}")


if __name__ == "__main__":
    main()
