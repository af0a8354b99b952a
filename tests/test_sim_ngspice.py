"""Cross-check of the simulator against ngspice.

The same network is written as a netlist: the transducer capacitance in charge form (an
auxiliary node carries Q = Ca(t)·(V(a) − V(o)); a 1 F capacitor driven by it gives
dQ/dt, which a current-controlled source injects from a to o), because ngspice's
behavioural capacitor drops the V·dC/dt term. The Zener clamp is a behavioural current
source with the same piecewise-linear law. Transient waveforms of Vm = vg − vj agree
within 0.5 % RMS (measured: ≈ 2e-5); the comparison starts after 1 ms because the two
programs define the state at t = 0 differently (ngspice's `uic` solves node voltages at
t = 0, we start from the zero state), and that start-up decays in ≈ 50 µs.
"""

from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest
from selfsense import sim

NGSPICE = shutil.which("ngspice")
pytestmark = pytest.mark.skipif(
    NGSPICE is None, reason="ngspice is not installed (apt-get install -y ngspice)"
)

TOL_RMS = 5e-3


def netlist(
    net: sim.Board,
    f: float,
    amp: float,
    ca_expr: str,
    hv_src: str,
    t_end: float,
    t_step: float,
    rp: float,
    max_step: float | None = None,
) -> str:
    c, sp = net.circuit, net.supply
    zener = ""
    if math.isfinite(net.clamp.v):
        zv, zr = net.clamp.v, net.clamp.r
        zener = (
            f"Bz j 0 I = V(j) > {zv} ? (V(j)-{zv})/{zr} : (V(j) < -{zv} ? (V(j)+{zv})/{zr} : 0)\n"
        )
    rp_line = f"Rp a o {rp}\n" if math.isfinite(rp) else ""
    if math.isfinite(sp.r_source):  # the HV source's own output resistance
        rp_line += f"Rsrc o h {sp.r_source}\n"
    return f"""* selfsense simulator cross-check
Vg g 0 SIN(0 {amp} {f} 0 0 90)
Rm g j {c.rm}
Ct j 0 {c.ct}
{zener}Rs j a {c.rs}
Bq qa 0 V = ({ca_expr}) * (V(a)-V(o))
Vsense qa qb 0
C1 qb 0 1
Fca a o Vsense 1
{rp_line}{hv_src}
Rpp o h {sp.rpp}
Rps o c {sp.rps}
Cf c h {sp.cf}
.options reltol=1e-6 abstol=1e-15 vntol=1e-9 method=gear
.control
set filetype=ascii
tran {t_step} {t_end} 0 {max_step or t_step / 5} uic
linearize v(g) v(j)
wrdata out.txt v(g) v(j)
quit
.endc
.end
"""


def run_ngspice(tmp_path, text: str) -> tuple[np.ndarray, np.ndarray]:
    (tmp_path / "t.cir").write_text(text)
    p = subprocess.run(
        [NGSPICE, "-b", "t.cir"], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert p.returncode == 0, p.stdout + p.stderr
    d = np.loadtxt(tmp_path / "out.txt")
    return d[:, 0], d[:, 1] - d[:, 3]


def compare(t_sp, vm_sp, run, skip: float) -> float:
    n = min(t_sp.size, run.t.size)
    assert np.allclose(t_sp[:n], run.t[:n], atol=1e-12)
    sel = run.t[:n] >= skip
    e = run.internals["vm"][:n][sel] - vm_sp[:n][sel]
    return float(np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(vm_sp[:n][sel] ** 2)))


def test_fixed_capacitance_matches_ngspice(tmp_path):
    cfg = sim.upgrade_board(substeps=4)
    cfg.board = cfg.board.replace(clamp={"v": math.inf})
    t_sp, vm_sp = run_ngspice(
        tmp_path, netlist(cfg.board, 10e3, 12.0, "200p", "Vhv h 0 DC 0", 10e-3, 1e-6, math.inf)
    )
    run = sim.simulate(cfg, 10e-3, ca=200e-12, record=True, settle=False)
    err = compare(t_sp, vm_sp, run, 1e-3)
    print(f"fixed C: RMS difference {err:.2e}")
    assert err < TOL_RMS


def test_varying_capacitance_under_kilovolts_with_clamp_matches_ngspice(tmp_path):
    # Ca 200 pF ± 50 % and HV 3 kV ± 1 kV at 50 Hz, a +1 kV step in 3 µs at 20 ms (drives
    # the junction into the Zener clamp), Rp = 1 GΩ.
    cfg = sim.upgrade_board(substeps=4)
    net = cfg.board
    rp = 1e9
    t_step = 20e-3
    hv = f"Vhv h 0 SIN(3000 1000 50 0 0 0)\nVst h2 h PWL(0 0 {t_step} 0 {t_step + 3e-6} 1000)"
    text = netlist(
        net, 10e3, 12.0, "200p*(1+0.5*sin(2*3.141592653589793*50*time))", hv, 40e-3, 1e-6, rp
    )
    # the step source sits between h and h2: the supply network hangs from h2
    text = text.replace("Rpp o h ", "Rpp o h2 ").replace("Cf c h ", "Cf c h2 ")
    t_sp, vm_sp = run_ngspice(tmp_path, text)

    def ca(t):
        return 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 50 * t))

    cmd = sim.waveforms.sine(1000, 50, offset=3000) + sim.waveforms.ramp(
        0, 1000, t_step, t_step + 3e-6
    )
    run = sim.simulate(cfg, 40e-3, ca=ca, rp=rp, command=cmd, record=True, settle=False)
    assert np.max(np.abs(run.internals["vj"])) > net.clamp.v  # the clamp was exercised
    err = compare(t_sp, vm_sp, run, 1e-3)
    # and around the step alone
    win = (run.t >= t_step - 1e-4) & (run.t <= t_step + 2e-4)
    n = min(t_sp.size, run.t.size)
    e = run.internals["vm"][:n][win[:n]] - vm_sp[:n][win[:n]]
    err_step = float(np.sqrt(np.mean(e**2)) / np.sqrt(np.mean(vm_sp[:n][win[:n]] ** 2)))
    print(f"varying C + HV + clamp: RMS difference {err:.2e}, around the step {err_step:.2e}")
    assert err < TOL_RMS
    assert err_step < 2 * TOL_RMS


def test_seed_rate_matches_ngspice(tmp_path):
    # 40 kHz ADC, 1 kHz tone, automatic substeps, Ca moving at 5 Hz, HV 3 kV ± 1 kV at 5 Hz.
    cfg = sim.seed_board()
    cfg.board = cfg.board.replace(clamp={"v": math.inf})
    text = netlist(
        cfg.board,
        1e3,
        12.0,
        "200p*(1+0.5*sin(2*3.141592653589793*5*time))",
        "Vhv h 0 SIN(3000 1000 5 0 0 0)",
        0.2,
        25e-6,
        math.inf,
    )
    t_sp, vm_sp = run_ngspice(tmp_path, text)

    def ca(t):
        return 200e-12 * (1 + 0.5 * np.sin(2 * np.pi * 5 * t))

    run = sim.simulate(
        cfg, 0.2, ca=ca, command=sim.waveforms.sine(1000, 5, offset=3000), record=True, settle=False
    )
    err = compare(t_sp, vm_sp, run, 1e-3)
    print(f"seed rate: RMS difference {err:.2e}")
    assert err < TOL_RMS


def test_replayed_line_above_the_sample_rate_matches_ngspice(tmp_path):
    # 40 kHz ADC, 1 kHz tone; the supply carries a 70.15 kHz, 5 V line on 1 kV, replayed
    # from a 400 kS/s record (band-limited onto the substep grid, automatic substeps: 99,
    # run as 4 × 25 at 160 kHz);
    # ngspice has the line as an exact sine.
    cfg = sim.seed_board()
    cfg.board = cfg.board.replace(clamp={"v": math.inf})
    line, rate = 70.15e3, 400e3
    rec = 5 * np.cos(2 * np.pi * line * np.arange(40_000) / rate)
    cmd = sim.waveforms.from_samples(rec, rate) + 1000.0
    assert sim.substeps_for(cfg, cmd) == 99
    t_end = 20e-3
    text = netlist(
        cfg.board,
        1e3,
        12.0,
        "200p",
        f"Vhv h 0 SIN(1000 5 {line} 0 0 90)",
        t_end,
        25e-6,
        math.inf,
        max_step=0.1e-6,
    )
    t_sp, vm_sp = run_ngspice(tmp_path, text)
    run = sim.simulate(cfg, t_end, ca=200e-12, command=cmd, record=True, settle=False)
    err = compare(t_sp, vm_sp, run, 1e-3)
    print(f"replayed 70 kHz line at 40 kHz: RMS difference {err:.2e}")
    assert err < TOL_RMS


def source_resistance_step(tmp_path, substeps: int) -> float:
    """RMS difference against ngspice of Vm around a +500 V step in 2 µs between two
    samples, behind a 5 MΩ source resistance (seed board, 40 kHz, clamp off)."""
    cfg = sim.seed_board(substeps=substeps)
    cfg.board = cfg.board.replace(clamp={"v": math.inf}, supply={"r_source": 5e6})
    t1 = 10.0123e-3
    t_end = 20e-3
    hv = f"Vhv h 0 PWL(0 1000 {t1} 1000 {t1 + 2e-6} 1500)"
    text = netlist(cfg.board, 1e3, 12.0, "200p", hv, t_end, 25e-6, math.inf, max_step=0.2e-6)
    # both start at the 1 kV operating point (ngspice's DC solution, the simulator's
    # settle), so that what is compared is the step
    t_sp, vm_sp = run_ngspice(tmp_path, text.replace(" uic", ""))
    cmd = sim.waveforms.ramp(1000, 1500, t1, t1 + 2e-6)
    run = sim.simulate(cfg, t_end, ca=200e-12, command=cmd, record=True)
    return compare(t_sp, vm_sp, run, 5e-3)


@pytest.mark.slow
def test_step_behind_a_source_resistance_matches_ngspice(tmp_path):
    errs = {m: source_resistance_step(tmp_path, m) for m in (1, 4, 16, 32)}
    print("step behind 5 MOhm: " + ", ".join(f"{m} substeps {e:.2e}" for m, e in errs.items()))
    # The step puts a ≈ 240 V spike on the junction (clamp off) that decays in ≈ 13 µs;
    # the command is taken at the substep ends, so the spike's timing inside the 25 µs
    # sample, and with it the error, falls with the substep count.
    assert errs[32] < errs[16] < errs[4] < errs[1]
    assert errs[16] < TOL_RMS
