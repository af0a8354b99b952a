"""Measure the health monitor's detection latency per fault and its false-alarm rate on
clean simulated streams, and write the "Faults" section of docs/reliability.md.

Usage: ``python docs/scripts/fault_table.py [--clean-windows 240000] [--seeds 5]``

Every figure comes from the circuit simulator (``selfsense.faults``) through the fused
pipeline with ``HealthConfig()`` defaults (``rs_rise = 20 kΩ`` for the electrode case).
"""
from __future__ import annotations

import argparse
import math
import platform
import re
import time
from pathlib import Path

import numpy as np

from selfsense import faults
from selfsense.health import Fault, HealthConfig, fault_counts

DOC = Path(__file__).resolve().parents[1] / "reliability.md"

DETECTED = {
    "breakdown": "loss tangent G/(ωCa) of the dielectric admittance 1/(Zt − Rs), Zt from the "
                 "window's phasors, above `max_tan_delta` = 0.25",
    "open circuit": "transducer admittance magnitude (of 1/Zt) below ω·`open_ca` (10 pF)",
    "short": "transducer impedance magnitude below `short_impedance` = 1 kΩ",
    "ADC clipping": "≥ `clip_fraction` = 10 % of the window's new samples at an ADC rail",
    "stuck channel": "a channel's peak-to-peak span over the window ≤ `stuck_span` = 2 mV at the ADC",
    "lost samples": "told by `Pipeline.gap(n)`: windows overlapping the gap",
    "HV step transient": "a Vm sample off the model (previous window's tones at absolute phase on a "
                         "baseline low-passed at f/4) by more than `transient_crest` = 1 × the tone amplitude",
    "electrode degradation": "multi-tone fit's Rs above its baseline by `rs_rise` (set: 20 kΩ) and 4 σ",
    "charge drift": "Ca at 0 V (after `drift_settle` = 0.5 s at ≤ 1 V) off its 0 V baseline by "
                    "> `drift_fraction` = 5 %",
}



def action(bit: Fault, cfg: HealthConfig) -> str:
    if bit & cfg.safe_mask:
        return (f"safe state: command ramped to 0 V at {cfg.ramp_rate / 1e3:g} kV/s, PID integrator frozen, "
                f"{'latched' if cfg.latch else 'auto-recover'}")
    if bit & cfg.hold_mask:
        return "window withheld from filter and PID (command held)"
    return "reported (add to `safe_mask` to act)"


def health_for(name: str) -> HealthConfig:
    return HealthConfig(rs_rise=20e3) if name == "electrode degradation" else HealthConfig()


def scenario_kw(name: str, board_name: str) -> dict:
    """Scenario parameters that differ by board."""
    if name == "breakdown" and board_name == "upgrade":
        return dict(rp=1e5, hv=20.0)  # tan δ = 1.06 at 10 kHz and 150 pF
    return {}


def latency(name: str, board_name: str, seed: int, shift: float) -> tuple[float, float, str, float]:
    """(windows, seconds, co-fired bits, windows to the first bit of any kind) from onset to
    the end of the detecting window."""
    fn = faults.SCENARIOS[name]
    cfg, n = faults.board(board_name)
    dt = n / cfg.fs
    kw = dict(seed=seed)
    if name == "charge drift":
        kw["pulse"] = (0.9 + shift * dt, 1.6 + shift * dt)
    elif name != "electrode degradation":
        kw["onset"] = 0.2 + shift * dt
    else:
        kw["onset"] = 0.3 + shift * dt
    kw.update(scenario_kw(name, board_name))
    s = fn(**kw) if name == "electrode degradation" else fn(board_name, **kw)
    w = s.run(s.pipeline(health=health_for(name)))["faults"]
    hits = np.flatnonzero(w & s.fault)
    if not hits.size:
        return math.inf, math.inf, "not detected", math.inf
    first = int(hits[0])
    lat = (first + 1) * n - s.onset
    any_bit = int(np.flatnonzero(w[s.onset // n:])[0]) + s.onset // n
    react = (any_bit + 1) * n - s.onset
    others = Fault(int(w[first]) & ~int(s.fault) & ~int(Fault.SAFE_STATE))
    return lat / n, lat / cfg.fs, "+".join(Fault.names(int(others))) or "-", react / n


def clean_rate(total_windows: int) -> list[dict]:
    """False alarms over clean streams: both boards × two noise models × three drives."""
    from selfsense.sim import presets

    drives = [(3000.0, 2500.0, 0.5), (3000.0, 1000.0, 5.0), (0.0, 0.0, 0.5)]
    noises = {"paper": presets.paper_noise, "trek": presets.trek_noise}
    configs = [(b, nz, d) for b in ("seed", "upgrade") for nz in noises for d in drives]
    per = total_windows // len(configs)
    rows = []
    for b, nz, (level, swing, f) in configs:
        cfg0, n = faults.board(b)
        chunk = 2000 if b == "seed" else 4000  # windows per simulated chunk (memory)
        done, alarms, events, seed = 0, 0, 0, 100
        bits: dict[str, int] = {}
        while done < per:
            m = min(chunk, per - done)
            s = faults.clean(b, m * n / cfg0.fs, seed=seed, level=level, swing=swing, f=f, noise=noises[nz](seed))
            w = s.run(s.pipeline(health=HealthConfig()))["faults"]
            alarms += int(np.count_nonzero(w))
            events += int(np.count_nonzero((w != 0) & (np.r_[0, w[:-1]] == 0)))
            for k, v in fault_counts(w).items():
                bits[k] = bits.get(k, 0) + v
            done += len(w)
            seed += 1
        hours = done * n / cfg0.fs / 3600
        rows.append(dict(board=b, noise=nz, drive=f"{level:g} ± {swing:g} V at {f:g} Hz" if swing else f"{level:g} V",
                         windows=done, hours=hours, alarms=alarms, events=events, bits=bits))
        print(f"  clean {b} {nz} {rows[-1]['drive']}: {done} windows, {alarms} alarm windows", flush=True)
    return rows


def safe_state_times() -> list[tuple[str, float, float]]:
    """Closed loop (seed, 600 pF setpoint, ~3 kV): windows to the safe state, s to 0 V."""
    out = []
    for name in ("open circuit", "breakdown", "short"):
        run = faults.closed_loop(name, duration=1.0, onset=0.5)
        safe = np.flatnonzero(run.faults & Fault.SAFE_STATE)
        zero = np.flatnonzero((run.command == 0.0) & (np.arange(len(run.command)) >= run.onset))
        out.append((name, float(safe[0] - run.onset + 1), float((zero[0] - run.onset + 1) * run.dt)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clean-windows", type=int, default=240_000, help="clean windows in total (default 240000)")
    ap.add_argument("--seeds", type=int, default=5, help="runs per fault and board, onsets spread over a window")
    args = ap.parse_args()
    t0 = time.time()
    cfg = HealthConfig()
    lat_rows = []
    for name, fn in faults.SCENARIOS.items():
        boards = ["seed"] if name == "electrode degradation" else ["seed", "upgrade"]
        for b in boards:
            res = [latency(name, b, seed, shift=(seed + 0.5) / args.seeds) for seed in range(args.seeds)]
            win = np.array([r[0] for r in res])
            sec = np.array([r[1] for r in res])
            co = sorted({r[2] for r in res})
            react = np.array([r[3] for r in res])
            s = fn() if name == "electrode degradation" else fn(b, **scenario_kw(name, b))
            lat_rows.append((name, b, s.fault, s.note, win, sec, co, react))
            print(f"{name} {b}: latency {win.max():.2f} windows, {sec.max() * 1e3:.1f} ms; with {co}", flush=True)
    rates = clean_rate(args.clean_windows)
    safe = safe_state_times()
    elapsed = time.time() - t0
    write(lat_rows, rates, safe, cfg, args, elapsed)


def write(lat_rows, rates, safe, cfg, args, elapsed) -> None:
    total_w = sum(r["windows"] for r in rates)
    total_h = sum(r["hours"] for r in rates)
    total_a = sum(r["alarms"] for r in rates)
    lines = [
        "## Faults",
        "",
        "Measured by `python docs/scripts/fault_table.py` "
        f"(`--clean-windows {args.clean_windows} --seeds {args.seeds}`, {elapsed / 60:.1f} min on "
        f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}); "
        "every stream comes from the circuit simulator (`selfsense.faults`, Trek-like supply, the "
        "noise that reproduces the seed paper's capacitance noise), through the fused pipeline "
        "with the health monitor at its defaults (`selfsense.health.HealthConfig()`, Hann windows, "
        "hop = window). Seed board: 40 kHz, 1 kHz tone, 400-sample windows (10 ms); upgrade: 1 MHz, "
        "10 kHz tone, 1000-sample windows (1 ms).",
        "",
        "Latency is from the fault's first sample to the end of the first window that raises its "
        f"bit, over {args.seeds} runs per row with the onset spread across a window (different "
        "noise seeds); ≤ 1 window means it was caught by the window the fault starts in. "
        "\"First bit\" is the same for the first window raising any bit. \"Also raised\" lists "
        "the other bits seen in the detecting window.",
        "",
        "Every fault raises a bit in the window it starts in or the next (\"first bit\" ≤ 2 "
        "windows: onsets late in a window are seen by the next one), often `HV_TRANSIENT` from the "
        "fault's own step, which holds the controller. Faults judged from the impedance "
        "(breakdown, open, short) are named from the first window without sample-level faults: "
        "the next window, or the one after when the fault's own transient spills across the "
        "window boundary (late onsets, up to the measured maximum below).",
        "",
        "| fault | board | simulated how | detected how | bit | latency, windows (max) | latency (max) | first bit, windows (max) | also raised | safe action |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, b, bit, note, win, sec, co, react in lat_rows:
        lines.append(f"| {name} | {b} | {note} | {DETECTED[name]} | `{bit.name}` | {win.max():.2f} | "
                     f"{sec.max() * 1e3:.2f} ms | {react.max():.2f} | {', '.join(co)} | {action(bit, cfg)} |")
    ub = 3.0 / total_h if total_h else math.inf
    lines += [
        "",
        "The charge-drift latency includes `drift_settle` (0.5 s at 0 V before Ca is compared with "
        "its 0 V baseline, for the actuator to relax): the offset is only observable at 0 V.",
        "",
        f"**False alarms on clean streams:** {total_a} alarm windows in {total_w} clean windows "
        f"({total_h:.2f} h of stream time), i.e. {total_a / total_h:.3g} windows per hour "
        f"(95 % upper bound with none seen: {ub:.3g} per hour), over both boards, two noise models "
        "(`paper_noise`, `trek_noise`) and three HV drives:",
        "",
        "| board | noise | HV drive | windows | hours | alarm windows | alarm events | bits |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rates:
        lines.append(f"| {r['board']} | {r['noise']} | {r['drive']} | {r['windows']} | {r['hours']:.3f} | "
                     f"{r['alarms']} | {r['events']} | {r['bits'] or '-'} |")
    lines += [
        "",
        "**Safe state under control** (`faults.closed_loop`: seed board, Ca held at 600 pF through "
        "the pipeline's PID at ≈ 3 kV, default `HealthConfig`):",
        "",
        "| fault | windows to the safe state | time until the command is 0 V |",
        "| --- | --- | --- |",
    ]
    for name, w, t in safe:
        lines.append(f"| {name} | {w:g} | {t * 1e3:.0f} ms |")
    lines += [
        "",
        "Limits, as measured and as designed:",
        "",
        "* A breakdown under kV whose leak current drives the junction into the Zener clamp saturates "
        "the window: it raises `CLIPPED` (in the safe mask) first and `BREAKDOWN` once the phasors "
        "are usable; a short under HV does the same. The breakdown and short rows above are at 200 V "
        "and 0 V (20 V and 1e5 Ω on the upgrade, where a 1 MΩ leak is only tan δ = 0.1 at 10 kHz).",
        "* A partial leak under kV with tan δ below the threshold (e.g. 10-100 MΩ at 1-10 nF) is not "
        "flagged: its signature is a DC shift of Vm, which the HV drive's own displacement current "
        "C·dV/dt also produces.",
        "* With one tone an Rs rise and a loss are the same impedance change (Zt = Rs − j/ωCa vs "
        "1/(G + jωCa)): `BREAKDOWN` covers both; only the multi-tone fit separates `ELECTRODE`.",
        "* A command stepped once per window through the 350 V/µs amplifier is itself a junction "
        "transient (`HV_TRANSIENT`, whose windows the controller skips by default: `hold_mask`); the "
        "closed-loop harness interpolates the DAC across the window. A loop that steps its DAC "
        "should drop `HV_TRANSIENT` from `hold_mask`, or it holds every other window.",
        "* A fault that steps the junction (breakdown, open, short) raises `HV_TRANSIENT` in the "
        "window it starts in; the network faults are judged only from windows without sample-level "
        "faults (a mid-window 10 kV step alone reads Ca 331 pF for 150 pF, tan δ 1.25), so they are "
        "named by the next window; the controller is held meanwhile.",
        "* Lost samples are detected only when the stream says so (`Pipeline.gap(n)`, e.g. from a "
        "frame counter); the detectors are then advanced over the gap so later windows keep their "
        "absolute phase (bit-identical to an uncut stream).",
        "",
    ]
    section = "\n".join(lines)
    text = DOC.read_text() if DOC.exists() else "# Reliability\n\n"
    if "## Faults" in text:
        text = re.sub(r"## Faults\n.*?(?=\n## |\Z)", section.rstrip("\n") + "\n", text, flags=re.S)
    else:
        text = text.rstrip("\n") + "\n\n" + section
    DOC.write_text(text)
    print(f"wrote {DOC}")


if __name__ == "__main__":
    main()
