#!/usr/bin/env python3
"""Long-run soak of the fused ``selfsense.pipeline.Pipeline``.

Streams ``--samples`` two-channel int16 frames (default 1e9: 1000 s of a 1 MHz ADC) of a
simulated actuator through the whole fused pipeline (demodulation, phasor solve,
calibration, low-pass, PID) in chunks of odd, varying sizes, and samples along the way

* the capacitance error of every window against the truth (the actuator's Ca is known at
  every window: it follows a slow sine, and the codes come from the exact forward model),
  summarised per segment as RMS and mean relative error;
* the process's resident memory (``VmRSS`` from ``/proc/self/status``).

Case: fs = 1 MHz, f = 10 kHz, N = H = 1000 (1 kHz updates), the authors' board
(Rm 31.1 kOhm, Ct 220 pF) and supply, 12 V sensing sine; Ca(k) = 250 pF + 100 pF *
sin(2 pi k / 1000) (a 1 Hz actuation; every error segment holds whole cycles); Vnet and Vm in codes of 1 mV with
Gaussian noise of ``--noise`` codes RMS (default 2) on Vm, rounded to int16. The noise comes
from a precomputed bank sliced at a random offset per buffer, so generation is cheap.

A straight line is fitted to each sampled series against the sample count; the run
passes when neither drifts:

* error: the fitted change of the RMS relative error over the run is below
  ``--err-drift`` (default 5 %) of its mean, and so is the change of the mean (bias);
* memory: after the first 10 % of the run (warm-up), the peak RSS of the second half of
  the samples exceeds that of the first half by less than ``--rss-growth`` (default
  4 MiB; with 1e9 frames that is under 4 bytes per window, ~350 bytes per call).

Prints a summary (``--json`` writes it), optionally the figure (``--plot``); exit status 0
for PASS, 1 for FAIL::

    python benches/soak_pipeline.py                                   # the full 1e9 soak
    python benches/soak_pipeline.py --samples 2e7 --segments 20       # the CI-sized version
    python benches/soak_pipeline.py --json soak.json --plot docs/figures/soak_pipeline.png
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import asdict, dataclass, field

import numpy as np

FS, F, N = 1e6, 1e4, 1000
RM, CT, RS = 31.1e3, 220e-12, 1.0
RPS, RPP, CF = 70.7, 6.4e9, 3000e-12
VNET = 12.0  # V
CODES_PER_VOLT = 1000.0
CA0, DCA, CA_PERIOD = 250e-12, 100e-12, 1000  # F, F, windows (1 s: a 1 Hz actuation)
POLY = [0.0, 1e8]  # Ca -> displacement, m/F
PID = dict(kp=0.045, ki=0.9, kd=0.001, out_min=0.0, out_max=1.2)
BUFFER_WINDOWS = 997  # generation buffer: 997 windows (not a round number)
NOISE_BANK = (1 << 21) + 17
CHUNKS = (99_991, 1, 333_331, 7, 65_537, 999, 250_001, 12_345, 3)


def rss_bytes() -> int:
    """Resident set size of this process, bytes (Linux ``/proc``; ``resource`` peak elsewhere)."""
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:  # pragma: no cover - not Linux
        pass
    import resource  # pragma: no cover

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # pragma: no cover


def true_ca(k: np.ndarray) -> np.ndarray:
    """The actuator's capacitance during window ``k``, F."""
    return CA0 + DCA * np.sin(2.0 * np.pi * (k % CA_PERIOD) / CA_PERIOD)


def build():
    from selfsense import Circuit, Supply
    from selfsense._core import CalibrationMap
    from selfsense.pipeline import build_pipeline

    circuit, supply = Circuit(rm=RM, ct=CT, rs=RS), Supply(rps=RPS, rpp=RPP, cf=CF)
    pipe = build_pipeline(
        F,
        FS,
        N,
        circuit=circuit,
        supply=supply,
        calibration=CalibrationMap.polynomial(POLY),
        filter_cutoff=5.0,
        pid=PID,
    )
    pipe.setpoint = 0.025
    return pipe, circuit, supply


class Source:
    """Window-aligned buffers of int16 codes of the simulated actuator, from the exact
    forward model; the reference phase comes from the integer sample index (f/fs = 1/100,
    so every window holds 10 whole cycles and one table serves all windows)."""

    def __init__(self, circuit, supply, noise: float, seed: int) -> None:
        from selfsense import forward

        self.forward = lambda ca: forward(ca, circuit, supply, F, VNET).vm
        n = np.arange(N)
        th = 2.0 * np.pi * ((n * int(F)) % int(FS)) / FS  # exact integer phase reduction
        self.cos, self.sin = np.cos(th), np.sin(th)
        self.rng = np.random.default_rng(seed)
        self.noise = self.rng.normal(0.0, noise, NOISE_BANK) if noise > 0 else None
        self.vnet_codes = np.round(VNET * CODES_PER_VOLT * self.cos).astype(np.int16)
        self.buf = np.empty((BUFFER_WINDOWS, N, 2), np.int16)

    def block(self, k0: int, windows: int) -> tuple[np.ndarray, np.ndarray]:
        """Codes of windows ``[k0, k0 + windows)`` as ``(windows*N, 2)`` int16, and their Ca."""
        ca = true_ca(np.arange(k0, k0 + windows))
        vm = self.forward(ca) * CODES_PER_VOLT
        b = self.buf[:windows]
        v = vm.real[:, None] * self.cos - vm.imag[:, None] * self.sin  # Re(vm e^{jwn})
        if self.noise is not None:
            off = int(self.rng.integers(0, NOISE_BANK - windows * N))
            v += self.noise[off : off + windows * N].reshape(windows, N)
        b[:, :, 1] = np.round(v)
        b[:, :, 0] = self.vnet_codes
        return b.reshape(-1, 2), ca


@dataclass
class Soak:
    samples: int
    seconds: float = 0.0
    windows: int = 0
    calls: int = 0
    at: list[int] = field(default_factory=list)  # sample count at each segment's end
    err_rms: list[float] = field(default_factory=list)  # RMS relative Ca error per segment
    err_mean: list[float] = field(default_factory=list)  # mean relative Ca error per segment
    err_max: list[float] = field(default_factory=list)  # max |relative Ca error| per segment
    rss: list[int] = field(default_factory=list)  # bytes, at each segment's end
    bad_windows: int = 0  # windows whose solve failed (NaN Ca)


def run(
    samples: int, segments: int = 100, noise: float = 2.0, seed: int = 0, progress: bool = False
) -> Soak:
    """Stream ``samples`` frames through a fresh pipeline; sample error and RSS ``segments`` times."""
    pipe, circuit, supply = build()
    src = Source(circuit, supply, noise, seed)
    res = Soak(samples=int(samples))
    total_windows = int(samples) // N
    # whole Ca cycles per segment, so the error's dependence on Ca averages out of the trend
    seg_windows = max(CA_PERIOD, total_windows // segments // CA_PERIOD * CA_PERIOD)
    chunk_i, k_gen, k_out = 0, 0, 0
    acc = [0.0, 0.0, 0.0, 0]  # sum err^2, sum err, max |err|, count in this segment
    t0 = time.perf_counter()
    pending = np.empty((0, 2), np.int16)
    ca_true = np.empty(0)
    while k_out < total_windows:
        w = min(BUFFER_WINDOWS, total_windows - k_gen)
        if w > 0:
            x, ca = src.block(k_gen, w)
            k_gen += w
            x = np.concatenate([pending, x]) if len(pending) else x
            ca_true = np.concatenate([ca_true, ca])
        else:
            x = pending
        i = 0
        while i < len(x):
            c = CHUNKS[chunk_i % len(CHUNKS)]
            if i + c > len(x) and w > 0:
                break  # carry the rest over to the next buffer
            c = min(c, len(x) - i)
            rec = pipe.process(x[i : i + c])
            chunk_i += 1
            i += c
            m = len(rec)
            if m == 0:
                continue
            err = rec["ca"] / ca_true[:m] - 1.0
            ca_true = ca_true[m:]
            bad = ~np.isfinite(err)
            res.bad_windows += int(bad.sum())
            e = err[~bad]
            # a segment boundary may fall inside this call's windows: split there
            j = 0
            while j < len(e):
                take = min(len(e) - j, seg_windows - acc[3])
                part = e[j : j + take]
                acc[0] += float(part @ part)
                acc[1] += float(part.sum())
                acc[2] = max(acc[2], float(np.max(np.abs(part))))
                acc[3] += take
                j += take
                k_out += take
                if acc[3] == seg_windows:
                    res.at.append(k_out * N)
                    res.err_rms.append(math.sqrt(acc[0] / acc[3]))
                    res.err_mean.append(acc[1] / acc[3])
                    res.err_max.append(acc[2])
                    res.rss.append(rss_bytes())
                    acc = [0.0, 0.0, 0.0, 0]
                    if progress:
                        el = time.perf_counter() - t0
                        print(
                            f"# {k_out * N:.3e} samples  rms err {res.err_rms[-1]:.3e}  "
                            f"rss {res.rss[-1] / 2**20:.1f} MiB  {el:.0f} s",
                            file=sys.stderr,
                            flush=True,
                        )
            k_out += int(bad.sum())
        pending = x[i:].copy()  # x may be a view of the reused generation buffer
        if w == 0:
            break
    res.seconds = time.perf_counter() - t0
    res.windows = k_out
    res.calls = chunk_i
    return res


def slope(x: list[float] | np.ndarray, y: list[float] | np.ndarray) -> tuple[float, float]:
    """Least-squares slope of ``y`` against ``x`` and its standard error."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 3:
        return 0.0, math.inf
    xm = x - x.mean()
    b = float(xm @ (y - y.mean()) / (xm @ xm))
    r = y - y.mean() - b * xm
    se = math.sqrt(float(r @ r) / (len(x) - 2) / float(xm @ xm))
    return b, se


def verdict(res: Soak, err_drift: float = 0.05, rss_growth: float = 4 * 2**20) -> dict:
    """Drift figures and PASS/FAIL (see the module docstring for the criteria)."""
    at = np.asarray(res.at, float)
    span = at[-1] - at[0] if len(at) > 1 else 0.0
    b_rms, se_rms = slope(at, res.err_rms)
    b_mean, se_mean = slope(at, res.err_mean)
    rms_mean = float(np.mean(res.err_rms))
    warm = max(1, len(res.rss) // 10)
    rss_after = np.asarray(res.rss[warm:], float)
    b_rss, se_rss = slope(at[warm:], rss_after)
    half = len(rss_after) // 2
    # a leak raises the later peaks; buffers alive at the moment of sampling move single
    # samples by a few MiB either way, and they do so in both halves alike
    rss_growth_seen = float(np.max(rss_after[half:]) - np.max(rss_after[: max(half, 1)]))
    out = dict(
        samples=res.samples,
        windows=res.windows,
        calls=res.calls,
        seconds=res.seconds,
        samples_per_s=res.windows * N / res.seconds if res.seconds else math.nan,
        bad_windows=res.bad_windows,
        err_rms_mean=rms_mean,
        err_rms_min=float(np.min(res.err_rms)),
        err_rms_max=float(np.max(res.err_rms)),
        err_abs_max=float(np.max(res.err_max)),
        err_mean_mean=float(np.mean(res.err_mean)),
        err_rms_slope_per_1e9=b_rms * 1e9,
        err_rms_slope_se_per_1e9=se_rms * 1e9,
        err_rms_change_over_run=b_rms * span,
        err_mean_slope_per_1e9=b_mean * 1e9,
        err_mean_slope_se_per_1e9=se_mean * 1e9,
        err_mean_change_over_run=b_mean * span,
        rss_first=res.rss[0],
        rss_after_warmup=int(rss_after[0]),
        rss_last=res.rss[-1],
        rss_max=max(res.rss),
        rss_growth_after_warmup=int(rss_growth_seen),
        rss_slope_bytes_per_1e9=b_rss * 1e9,
        rss_slope_se_bytes_per_1e9=se_rss * 1e9,
        bound_err_change=err_drift * rms_mean,
        bound_rss_growth=rss_growth,
    )
    ok = (
        res.bad_windows == 0
        and abs(out["err_rms_change_over_run"]) < err_drift * rms_mean
        and abs(out["err_mean_change_over_run"]) < err_drift * rms_mean
        and out["rss_growth_after_warmup"] < rss_growth
    )
    out["pass"] = bool(ok)
    return out


def plot(res: Soak, summary: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    at = np.asarray(res.at) / 1e9
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 4.8), sharex=True)
    a1.plot(at, np.asarray(res.err_rms) * 100, ".-", ms=3, label="RMS per segment")
    a1.plot(at, np.abs(res.err_mean) * 100, ".", ms=3, label="|mean| per segment")
    a1.set_ylabel("Ca error, %")
    a1.set_yscale("log")
    a1.legend(fontsize=8)
    a1.set_title(f"soak: {summary['samples']:.2g} frames, fused pipeline, int16 x 2", fontsize=10)
    a2.plot(at, np.asarray(res.rss) / 2**20, ".-", ms=3)
    a2.set_ylabel("RSS, MiB")
    a2.set_xlabel("frames streamed, 1e9")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--samples", type=float, default=1e9, help="frames to stream (each 2 int16 samples)"
    )
    ap.add_argument("--segments", type=int, default=200, help="error/RSS samples along the run")
    ap.add_argument("--noise", type=float, default=2.0, help="Vm noise, codes RMS")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--err-drift",
        type=float,
        default=0.05,
        help="allowed change of the error over the run, fraction of its mean",
    )
    ap.add_argument(
        "--rss-growth",
        type=float,
        default=4 * 2**20,
        help="allowed RSS growth after warm-up, bytes",
    )
    ap.add_argument("--json", help="write the summary and the series here")
    ap.add_argument("--plot", help="write the error/RSS figure here (PNG)")
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    res = run(int(args.samples), args.segments, args.noise, args.seed, progress=not args.quiet)
    summary = verdict(res, args.err_drift, args.rss_growth)
    for k, v in summary.items():
        print(f"{k}: {v:.6g}" if isinstance(v, float) else f"{k}: {v}")
    print("PASS" if summary["pass"] else "FAIL")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(summary=summary, series=asdict(res)), fh, indent=1)
    if args.plot:
        plot(res, summary, args.plot)
    return 0 if summary["pass"] else 1


if __name__ == "__main__":
    sys.exit(main())
