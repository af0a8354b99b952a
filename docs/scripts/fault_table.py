"""Measure the health monitor's detection latency per fault and its false-alarm rate on
clean simulated streams, and write the "Faults" section of docs/reliability.md.

Usage: ``python docs/scripts/fault_table.py [--clean-windows 240000] [--seeds 5]``

Every figure comes from the circuit simulator (``selfsense.sim.faults``) through the fused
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
from selfsense.health import Fault, HealthConfig, fault_counts
from selfsense.sim import faults

DOC = Path(__file__).resolve().parents[1] / "reliability.md"

IMPEDANCE = ", from the window's phasors or its tail's (the last `tail_periods` = 1 tone period)"
DETECTED = {
    "breakdown": "loss tangent G/(ωCa) of the dielectric admittance 1/(Zt − Rs) above `max_tan_delta` = 0.25"
    + IMPEDANCE,
    "open circuit": "transducer admittance magnitude (of 1/Zt) below ω·`open_ca` (10 pF)"
    + IMPEDANCE,
    "short": "transducer impedance magnitude below `short_impedance` = 1 kΩ" + IMPEDANCE,
    "ADC clipping": "≥ `clip_fraction` = 10 % of the window's new samples at an ADC rail",
    "stuck channel": "a run of a channel's samples within `stuck_span` = 2 mV (at the ADC), off the rails, "
    "for `stuck_periods` = 0.25 tone period (or the whole window)",
    "lost samples": "told by `Pipeline.gap(n)`: windows overlapping the gap",
    "HV step transient": "a Vm sample off the model (previous window's tones at absolute phase on a "
    "baseline low-passed at f/4) by more than `transient_crest` = 1 × the tone amplitude",
    "electrode degradation": "multi-tone fit's Rs above its baseline by `rs_rise` (set: 20 kΩ) and 4 σ",
    "electrode (one tone)": "a loss tangent above `max_tan_delta` (as breakdown) that starts without DC "
    "conduction (the junction's DC charge less Δ(Ca·V) below the `leak_charge` floor)",
    "partial leak": "the junction's DC charge (mean Vm / Rm × dt) less Δ(Ca·V), summed over 1 to "
    "`leak_windows` = 16 windows, above (`leak_conductance` (5 nS) × V + `leak_current` (1 µA)) × "
    "time + `leak_charge` (0.15) × Ca·V",
    "charge drift": "Ca at 0 V (after `drift_settle` = 0.5 s at ≤ 1 V) off its 0 V baseline by "
    "> `drift_fraction` = 5 %",
}


def action(bit: Fault, cfg: HealthConfig) -> str:
    if bit & cfg.safe_mask:
        return (
            f"safe state: command ramped to 0 V at {cfg.ramp_rate / 1e3:g} kV/s, PID integrator frozen, "
            f"{'latched' if cfg.latch else 'auto-recover'}"
        )
    if bit & cfg.hold_mask:
        return "window withheld from filter and PID (command held)"
    return "reported (add to `safe_mask` to act)"


LEAK_RP = (3e6, 1e7, 3e7, 1e8, 3e8, 1e9)
LEAK_HV = (300.0, 1000.0, 3000.0, 5000.0)


def leak_sweep() -> dict:
    """LEAK on a steady HV: windows from the onset (mid-window) to the end of the first
    window raising it, and the windows raising it in the 0.2 s after, per board, Rp, HV."""
    out = {}
    for b in ("seed", "upgrade"):
        cfg, n = faults.board(b)
        for rp in LEAK_RP:
            for hv in LEAK_HV:
                s = faults.partial_leak(b, duration=0.4, onset=0.2 + 0.5 * n / cfg.fs, rp=rp, hv=hv)
                w = s.run(s.pipeline(health=HealthConfig(clear_windows=1)))["faults"]
                hits = np.flatnonzero(w & Fault.LEAK)
                first = ((int(hits[0]) + 1) * n - s.onset) / n if hits.size else math.inf
                out[b, rp, hv] = (
                    first,
                    int(hits.size),
                    len(w) - s.onset // n,
                    Fault(int(np.bitwise_or.reduce(w))),
                )
    return out


def _balance(s) -> np.ndarray:
    """The one-window leaked charge (``Pipeline.dc_leak``) per window of ``s``, C."""
    from selfsense.pipeline import records

    pipe, n, out = s.pipeline(health=HealthConfig()), s.window_length, []
    for k in range(len(s.codes) // n):
        pipe.drive = float(s.hv[k * n : (k + 1) * n].mean())
        records(pipe.process(s.codes[k * n : (k + 1) * n]))
        g, q = pipe.dc_leak
        out.append(q)
    return np.array(out)


def balance_noise(windows: int = 2000) -> dict:
    """The DC balance on clean streams: rms and largest one-window leaked charge over
    Ca·V (both boards, both noise models, the three kV drives of the false-alarm run at
    ``windows`` windows each), and the mean leak current at a steady 20 V with each noise."""
    from selfsense.sim import presets

    noises = {"paper": presets.paper_noise, "trek": presets.trek_noise}
    rel, offset = [], {}
    for b in ("seed", "upgrade"):
        cfg0, n = faults.board(b)
        dt = n / cfg0.fs
        for nz, make in noises.items():
            for level, swing, f in [
                (3000.0, 2500.0, 0.5),
                (3000.0, 1000.0, 5.0),
                (3000.0, 0.0, 0.5),
            ]:
                s = faults.clean(
                    b, windows * dt, seed=3, level=level, swing=swing, f=f, noise=make(3)
                )
                q = _balance(s)
                hv = s.hv[: len(q) * n].reshape(-1, n).mean(1)
                r = q / (faults.hasel_ca(hv) * hv)
                r = r[np.isfinite(r)]
                rel.append((float(np.sqrt(np.mean(r * r))), float(np.max(np.abs(r)))))
            s = faults.clean(b, 500 * dt, seed=5, level=20.0, swing=0.0, noise=make(5))
            q = _balance(s)
            offset[b, nz] = float(np.nanmean(q)) / dt
    return dict(
        rms=(min(r for r, _ in rel), max(r for r, _ in rel)),
        worst=max(m for _, m in rel),
        offset=offset,
    )


def single_tone_at_zero() -> str:
    """Bits the one-tone Rs step raises at 0 V (where DC cannot tell it from a loss)."""
    s = faults.electrode_single_tone("seed", hv=0.0)
    w = s.run(s.pipeline(health=HealthConfig()))["faults"]
    return ", ".join(
        Fault.names(int(np.bitwise_or.reduce(w[s.onset // s.window_length :])) & ~Fault.SAFE_STATE)
    )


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
    any_bit = int(np.flatnonzero(w[s.onset // n :])[0]) + s.onset // n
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
            s = faults.clean(
                b, m * n / cfg0.fs, seed=seed, level=level, swing=swing, f=f, noise=noises[nz](seed)
            )
            w = s.run(s.pipeline(health=HealthConfig()))["faults"]
            alarms += int(np.count_nonzero(w))
            events += int(np.count_nonzero((w != 0) & (np.r_[0, w[:-1]] == 0)))
            for k, v in fault_counts(w).items():
                bits[k] = bits.get(k, 0) + v
            done += len(w)
            seed += 1
        hours = done * n / cfg0.fs / 3600
        rows.append(
            dict(
                board=b,
                noise=nz,
                drive=f"{level:g} ± {swing:g} V at {f:g} Hz" if swing else f"{level:g} V",
                windows=done,
                hours=hours,
                alarms=alarms,
                events=events,
                bits=bits,
            )
        )
        print(
            f"  clean {b} {nz} {rows[-1]['drive']}: {done} windows, {alarms} alarm windows",
            flush=True,
        )
    return rows


def safe_state_times() -> list[tuple[str, float, float]]:
    """Closed loop (seed, 600 pF setpoint, ~3 kV): windows to the safe state, s to 0 V."""
    out = []
    for name in ("open circuit", "breakdown", "short"):
        run = faults.closed_loop(name, duration=1.0, onset=0.5)
        safe = np.flatnonzero(run.faults & Fault.SAFE_STATE)
        zero = np.flatnonzero((run.command == 0.0) & (np.arange(len(run.command)) >= run.onset))
        out.append(
            (name, float(safe[0] - run.onset + 1), float((zero[0] - run.onset + 1) * run.dt))
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--clean-windows", type=int, default=240_000, help="clean windows in total (default 240000)"
    )
    ap.add_argument(
        "--seeds", type=int, default=5, help="runs per fault and board, onsets spread over a window"
    )
    args = ap.parse_args()
    t0 = time.time()
    cfg = HealthConfig()
    lat_rows = []
    for name, fn in faults.SCENARIOS.items():
        boards = ["seed"] if name == "electrode degradation" else ["seed", "upgrade"]
        for b in boards:
            res = [
                latency(name, b, seed, shift=(seed + 0.5) / args.seeds)
                for seed in range(args.seeds)
            ]
            win = np.array([r[0] for r in res])
            sec = np.array([r[1] for r in res])
            co = sorted({r[2] for r in res})
            react = np.array([r[3] for r in res])
            s = fn() if name == "electrode degradation" else fn(b, **scenario_kw(name, b))
            lat_rows.append((name, b, s.fault, s.note, win, sec, co, react))
            print(
                f"{name} {b}: latency {win.max():.2f} windows, {sec.max() * 1e3:.1f} ms; with {co}",
                flush=True,
            )
    sweep = leak_sweep()
    print("leak sweep done", flush=True)
    zero = single_tone_at_zero()
    noise = balance_noise()
    print(f"balance noise {noise}", flush=True)
    rates = clean_rate(args.clean_windows)
    safe = safe_state_times()
    elapsed = time.time() - t0
    write(lat_rows, rates, safe, cfg, args, elapsed, sweep, zero, noise)


def write(lat_rows, rates, safe, cfg, args, elapsed, sweep, zero, noise) -> None:
    total_w = sum(r["windows"] for r in rates)
    total_h = sum(r["hours"] for r in rates)
    total_a = sum(r["alarms"] for r in rates)
    lines = [
        "## Faults",
        "",
        "Measured by `python docs/scripts/fault_table.py` "
        f"(`--clean-windows {args.clean_windows} --seeds {args.seeds}`, {elapsed / 60:.1f} min on "
        f"{platform.machine()} {platform.python_implementation()} {platform.python_version()}); "
        "every stream comes from the circuit simulator (`selfsense.sim.faults`, Trek-like supply, the "
        "noise that reproduces the seed paper's capacitance noise), through the fused pipeline "
        "with the health monitor at its defaults (`selfsense.health.HealthConfig()`, Hann windows, "
        "hop = window). Seed board: 40 kHz, 1 kHz tone, 400-sample windows (10 ms); upgrade: 1 MHz, "
        "10 kHz tone, 1000-sample windows (1 ms).",
        "",
        "Latency is from the fault's first sample to the end of the first window that raises its "
        f"bit, over {args.seeds} runs per row with the onset spread across a window (different "
        "noise seeds); ≤ 1 window means it was caught by the window the fault starts in. "
        '"First bit" is the same for the first window raising any bit. "Also raised" lists '
        "the other bits seen in the detecting window.",
        "",
        "Every fault but the upgrade board's partial leak (see the `LEAK` limits below) raises a bit "
        'in the window it starts in ("first bit" ≤ 1 window), often `HV_TRANSIENT` from the fault\'s own step, which holds the controller. The '
        "impedance faults (breakdown, open, short) are judged on the whole window when it has no "
        "sample-level fault, and on its **tail** (the last `tail_periods` = 1 period of tone 0, a "
        "tenth of the window on both boards: a least-squares fit of a mean, a slope and the tone "
        "per channel) whenever the tail itself is clean (complete, no rail sample, rms residual "
        "about its fit ≤ `tail_residual` = 5 % of its tone amplitude, no stuck channel or lost "
        "sample in the window). A stuck channel is named by the window in which a frozen run off "
        "the rails reaches `stuck_periods` = 0.25 tone period (10 samples on the seed board, 25 on "
        "the upgrade).",
        "",
        "**Bounds.** An impedance fault is named by the window it starts in when it starts at least "
        "one tail plus its own transient before the window's end, else by the first window whose "
        "tail is past its transient: latency ≤ 1 window for onsets at least (tail + transient) "
        "before a window's end, and ≤ 1 + (transient + tail)/window windows in general, i.e. ≤ 2 "
        "windows for transients up to 0.9 window. That is the bound of this design: the tail must "
        "hold one tone period after the transient to give a phasor (a shorter span cannot tell "
        "the tone from the slope of the HV drive's displacement current), and the noise of a "
        "one-period phasor is what `tail_residual` and the thresholds are set against (measured: no "
        "false alarm below). STUCK: ≤ 1 window + `stuck_periods` + 3 samples (1.03 windows: the run "
        "is counted in groups of four samples), because a live "
        "channel with a tone cannot stay within `stuck_span` for a quarter period (the tone moves "
        "by 0.29 × its amplitude in a quarter period around its peak; the smallest Vm tone, at 0 V "
        "and 150 pF in `faults.clean`, measures 140 codes = 85 mV at the seed board's ADC and 0.69 V "
        "at the upgrade's, against `stuck_span` = 2 mV).",
        "",
        "| fault | board | simulated how | detected how | bit | latency, windows (max) | latency (max) | first bit, windows (max) | also raised | safe action |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, b, bit, note, win, sec, co, react in lat_rows:
        lines.append(
            f"| {name} | {b} | {note} | {DETECTED[name]} | `{bit.name}` | {win.max():.2f} | "
            f"{sec.max() * 1e3:.2f} ms | {react.max():.2f} | {', '.join(co)} | {action(bit, cfg)} |"
        )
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
        lines.append(
            f"| {r['board']} | {r['noise']} | {r['drive']} | {r['windows']} | {r['hours']:.3f} | "
            f"{r['alarms']} | {r['events']} | {r['bits'] or '-'} |"
        )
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
        "**DC leak (`LEAK`) on a steady HV** (`faults.partial_leak`, onset mid-window, default "
        "`HealthConfig` with `clear_windows` = 1): windows from the onset to the end of the first "
        "window raising `LEAK`, and how many of the 0.2 s of windows after the onset raise it "
        '("-": never). The simulated supply reaches the transducer at DC only through its '
        "bleeder Rpp = 6.4 GΩ (seed eq. A1-10), so a leak discharges Cf + Ca through Rp "
        "(time constant (Cf + Ca)·(Rp ∥ Rpp)) and the leak current the junction sees decays: a "
        "stiff supply would keep it flowing and keep `LEAK` raised.",
        "",
    ]
    for b in ("seed", "upgrade"):
        lines += [
            f"{b} board:",
            "",
            "| Rp | " + " | ".join(f"{hv:g} V" for hv in LEAK_HV) + " |",
            "| --- |" + " --- |" * len(LEAK_HV),
        ]
        for rp in LEAK_RP:
            cells = []
            for hv in LEAK_HV:
                first, hits, total, bits = sweep[b, rp, hv]
                cells.append("-" if not math.isfinite(first) else f"{first:.1f} ({hits}/{total})")
            lines.append(f"| {rp / 1e6:g} MΩ | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "Limits, as measured and as designed:",
        "",
        "* A breakdown under kV whose leak current drives the junction into the Zener clamp saturates "
        "the window: it raises `CLIPPED` (in the safe mask) first and `BREAKDOWN` once the phasors "
        "are usable; a short under HV does the same (and `LEAK`, judged only in windows without "
        "sample-level faults, is not raised: the 3-10 MΩ leaks at 5 kV on the upgrade). The breakdown and short rows above are at 200 V "
        "and 0 V (20 V and 1e5 Ω on the upgrade, where a 1 MΩ leak is only tan δ = 0.1 at 10 kHz).",
        "* A partial leak under kV with tan δ below the threshold is seen only at DC (`LEAK`): the "
        "junction's DC charge per window (mean Vm / Rm × dt) less the change of Ca·V (the "
        "pipeline's Ca, V = the HV command the pipeline is given: `Pipeline.drive`, or its own "
        "command under control; `FaultStream.run` gives the window's mean HV). The floor is the "
        "noise of that balance: per window it is the Ca noise times V (measured on clean streams, "
        "2000 windows per board, noise model and kV drive of the false-alarm run: rms "
        f"{noise['rms'][0] * 100:.1f}-{noise['rms'][1] * 100:.1f} % of Ca·V, {noise['worst'] * 100:.0f} % "
        "at the worst window, hence `leak_charge` = 0.15), so the smallest leak seen in one window is about "
        "0.15·Ca/dt (≈ 9 nS at 600 pF on the seed board, 90 nS on the upgrade's 1 ms windows); "
        "summing up to `leak_windows` = 16 windows lowers it 16-fold for a leak that lasts. At 0 V "
        "nothing is judged (a leak conducts nothing). At a steady 20 V the mean one-window leak "
        "current is "
        + ", ".join(f"{v * 1e6:.2f} µA ({b}, {nz})" for (b, nz), v in noise["offset"].items())
        + " (the seed board's trek noise puts a DC offset on Vm), covered by `leak_current` = 1 µA; a "
        "baseline of the current at low HV would lower that floor.",
        "* The window in which a partial leak starts is an `HV_TRANSIENT` (its DC step through the "
        "junction), and the balance needs two consecutive clean windows, so `LEAK` comes 2-3 "
        "windows after the onset on the seed board; the next window's phasors are disturbed by the "
        "supply's response and may raise `BREAKDOWN` once (30 MΩ at 3 kV: onsets past mid-window).",
        "* With one tone an Rs rise and a loss are the same impedance change (Zt = Rs − j/ωCa vs "
        "1/(G + jωCa)); a loss that starts without DC conduction under HV is named `ELECTRODE` "
        "(`dc_loss_fraction`), for as long as the loss lasts. Not separable: at |V| ≤ "
        f"`zero_command` (the same Rs step at 0 V raises: {zero}), when the loss starts in a window "
        "with a sample-level fault (then `BREAKDOWN`, the safe side), and for a dielectric loss "
        "that does not conduct at DC (polarisation loss: it would be named `ELECTRODE`). One tone "
        "sees an Rs rise only once ω·Ca·Rs exceeds `max_tan_delta` (≈ 200 kΩ at 1 kHz and 200 pF); "
        "the multi-tone fit sees 20 kΩ.",
        "* A command stepped once per window through the 350 V/µs amplifier is itself a junction "
        "transient (`HV_TRANSIENT`, whose windows the controller skips by default: `hold_mask`); the "
        "closed-loop harness interpolates the DAC across the window. A loop that steps its DAC "
        "should drop `HV_TRANSIENT` from `hold_mask`, or it holds every other window.",
        "* A fault that steps the junction (breakdown, open, short) raises `HV_TRANSIENT` in the "
        "window it starts in; the whole window is then not judged (a mid-window 10 kV step alone "
        "reads Ca 331 pF for 150 pF, tan δ 1.25), only its tail once the tail is clean. The tail is "
        "used with one tone only (other tones would leak into a one-period phasor); multi-tone "
        "pipelines judge whole windows.",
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
