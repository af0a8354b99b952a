"""Compare two simulator builds on 14 configurations: every ADC code and recording.

Reproduces the correctness figures of docs/performance-sim.md (composed-substep section):

    git worktree add /tmp/sim-old 7af43b3 && cd /tmp/sim-old && pip install -e .
    python /path/to/repo/docs/scripts/sim_kernel_compare.py save /tmp/old.npz
    cd /path/to/repo && pip install -e .
    python docs/scripts/sim_kernel_compare.py save /tmp/new.npz
    python docs/scripts/sim_kernel_compare.py cmp /tmp/old.npz /tmp/new.npz

`save` imports `selfsense` from the current directory's `python/` (the build under test).
The configurations cover 1, 2 and 3 substeps, tones exact and integrated, Trek, EMCO and
ideal supplies, three noise presets, clamped kV steps, three tones, DDS and an offset.
"""

import math
import os
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.getcwd(), "python"))
from selfsense import sim  # noqa: E402
from selfsense.sim import waveforms as wf  # noqa: E402


def cases():
    up = sim.upgrade_board
    sd = sim.seed_board
    yield (
        "up_quiet_1",
        up(substeps=1),
        dict(ca=wf.sine(100e-12, 5, 200e-12), command=wf.sine(0.2, 0.5, 0.6)),
        30000,
    )
    yield (
        "up_trek_noise_1",
        up(substeps=1, supply=sim.trek(), noise=sim.trek_noise(seed=3)),
        dict(ca=wf.sine(100e-12, 5, 200e-12), command=wf.sine(0.2, 0.5, 0.6), rp=1e9),
        30000,
    )
    yield (
        "up_trek_noise_auto",
        up(supply=sim.trek(), noise=sim.trek_noise(seed=4)),
        dict(ca=wf.sine(100e-12, 5, 200e-12), command=wf.sine(0.2, 0.5, 0.6)),
        20000,
    )
    yield (
        "up_integrated_3",
        replace(up(substeps=3, supply=sim.trek(), noise=sim.trek_noise(seed=5)), exact_tones=False),
        dict(ca=200e-12, command=0.6),
        20000,
    )
    yield (
        "seed_paper_noise",
        sd(supply=sim.trek(), noise=sim.paper_noise(seed=1)),
        dict(ca=wf.sine(50e-12, 1, 300e-12), command=wf.sine(0.2, 0.5, 0.6)),
        20000,
    )
    yield (
        "seed_2",
        sd(substeps=2, supply=sim.trek()),
        dict(ca=wf.sine(50e-12, 1, 300e-12), command=wf.sine(0.2, 0.5, 0.6)),
        20000,
    )
    # a kV step into the clamp (micro steps)
    yield (
        "seed_step_clamp",
        sd(substeps=1, supply=sim.trek()),
        dict(ca=500e-12, command=wf.ramp(0.0, 1.0, 0.05, 0.0501)),
        8000,
    )
    yield (
        "up_step_clamp_noise",
        up(substeps=1, supply=sim.trek(), noise=sim.trek_noise(seed=9)),
        dict(ca=500e-12, command=wf.ramp(0.0, 2.0, 0.005, 0.005001)),
        10000,
    )
    yield (
        "seed_step_clamp_3",
        sd(substeps=3, supply=sim.trek()),
        dict(ca=500e-12, command=wf.ramp(0.0, 1.0, 0.05, 0.0501)),
        8000,
    )
    mt = replace(
        sd(substeps=1),
        tones=[sim.Tone(4.0, 1e3), sim.Tone(4.0, 3.1e3, 0.3), sim.Tone(4.0, 7.3e3, 1.0)],
    )
    yield "seed_multitone", mt, dict(ca=wf.sine(50e-12, 1, 300e-12), rp=wf.sine(1e6, 2, 5e6)), 20000
    mt2 = replace(mt, substeps=2, supply=sim.trek(), noise=sim.trek_noise(seed=2))
    yield (
        "seed_multitone_2_noise",
        mt2,
        dict(ca=wf.sine(50e-12, 1, 300e-12), command=wf.ramp(0.0, 1.0, 0.1, 0.1001)),
        12000,
    )
    yield "seed_dds", replace(sd(substeps=2), dds=sim.DDS()), dict(ca=300e-12), 10000
    yield (
        "seed_emco",
        sd(supply=sim.emco(), noise=sim.emco_c80_noise(seed=1)),
        dict(ca=300e-12, command=wf.sine(1.0, 0.5, 2.0)),
        20000,
    )
    yield (
        "up_offset",
        replace(up(substeps=1), offset=0.5),
        dict(ca=wf.sine(100e-12, 50, 200e-12), rp=1e7),
        10000,
    )


def run(cfg, kw, n):
    s = sim.Simulator(cfg.to_dict())
    first = lambda v: v(np.zeros(1))[0] if callable(v) else v  # noqa: E731
    s.settle(first(kw.get("command", 0.0)), first(kw["ca"]), first(kw.get("rp", math.inf)))
    t = np.arange(n) / cfg.fs
    ev = lambda v: np.asarray(v(t), float) if callable(v) else float(v)  # noqa: E731
    codes, internals = s.process(
        n, ev(kw.get("command", 0.0)), ev(kw["ca"]), ev(kw.get("rp", math.inf)), True
    )
    out = {"codes": np.asarray(codes)}
    out.update({k: np.asarray(v) for k, v in internals.items()})
    return out


def save(path):
    d = {}
    for name, cfg, kw, n in cases():
        for k, v in run(cfg, kw, n).items():
            d[f"{name}/{k}"] = v
    np.savez(path, **d)


def compare(pa, pb):
    a, b = np.load(pa), np.load(pb)
    for nm in sorted({k.split("/")[0] for k in a.files}):
        ca, cb = a[f"{nm}/codes"].astype(int), b[f"{nm}/codes"].astype(int)
        dc = np.abs(ca - cb)
        row = f"{nm:24s} codes differ {np.count_nonzero(dc):5d}/{dc.size} max {dc.max()}"
        for k in ("vj", "vm", "q", "vhv"):
            key = f"{nm}/{k}"
            if key in a.files:
                x, y = a[key], b[key]
                scale = np.max(np.abs(x)) or 1.0
                row += f"  {k} {np.max(np.abs(x - y)) / scale:.1e}"
        print(row)


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "save":
        save(sys.argv[2])
    elif len(sys.argv) == 4 and sys.argv[1] == "cmp":
        compare(sys.argv[2], sys.argv[3])
    else:
        sys.exit(__doc__)
