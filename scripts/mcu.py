"""The host's side of the firmware run (``scripts/mcu.sh``): write the test vectors, and
check what the emulated MCU printed against the host pipeline on the same codes.

    python scripts/mcu.py vector OUT.bin                      # the ADC codes the firmware embeds
    python scripts/mcu.py check VECTOR.bin M4.elf M4.out M7.elf M7.out [--serial REC.npz] [--json OUT]
    python scripts/mcu.py docs RESULTS.json   # the tables of docs/mcu.md from check's JSON

The vectors: the seed board's network (forward model) at the seed's settings (40 kHz, a
1 kHz tone, N = 400 and 1600) and the upgrade's (1 MHz, a 10 kHz tone, N = 1000), Ca swept
200 ± 60 pF; codes are 1000 × the network volts (the firmware's loop,
``PipelineConfig::seed_loop``, has no chains: the solve takes the channels' ratio).

``check`` compares, for every vector and kernel, the MCU's Ca and commands with the host
twin (the same kernel in the host build of the core: expected bit-identical) and with the
host ``f64`` pipeline (the kernel's precision); prints the cost and memory tables; and,
with ``--serial``, compares the records read from the emulated UART by
``selfsense estimate --serial`` with the host twin's Ca rounded to float32.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np

#: (fs Hz, f Hz, N samples, windows) of the test vectors.
SETS = [(40e3, 1e3, 400, 20), (40e3, 1e3, 1600, 10), (1e6, 1e4, 1000, 20)]
KERNELS = ("iq", "iq_f32", "iq_q15")
#: Precision goal against the host f64 pipeline (relative Ca, noise-free).
CA_GOAL = 1e-4
#: The board each emulated core stands for, and its clock (Hz): the CPU share is read
#: against it, at one instruction per cycle.
BOARDS = {"cortex-m4": ("Teensy 3.6", 180e6), "cortex-m7": ("Teensy 4.x", 600e6)}


def vector(path: str) -> None:
    from selfsense.board import resolve
    from selfsense.solve import forward_codes

    b = resolve("seed")
    out = [struct.pack("<I", len(SETS))]
    for fs, f, n, windows in SETS:
        cas = 200e-12 + 60e-12 * np.sin(np.linspace(0, 3, windows))
        codes = forward_codes(cas, b.circuit, b.supply, f, fs, n).astype("<i2")
        out.append(struct.pack("<ddII", fs, f, n, windows) + codes.tobytes())
    Path(path).write_bytes(b"".join(out))


def _read(path: str) -> list[tuple[float, float, int, int, np.ndarray]]:
    raw = Path(path).read_bytes()
    (count,) = struct.unpack_from("<I", raw)
    at, sets = 4, []
    for _ in range(count):
        fs, f, n, windows = struct.unpack_from("<ddII", raw, at)
        codes = np.frombuffer(raw, dtype="<i2", count=2 * n * windows, offset=at + 24)
        sets.append((fs, f, n, windows, codes.reshape(-1, 2)))
        at += 24 + 4 * n * windows
    return sets


def _parse(run: str) -> dict:
    """The firmware's output lines, by kind."""
    out: dict = {"cost": {}, "memory": {}, "record": {}, "set": {}, "errors": []}
    for line in Path(run).read_text().splitlines():
        key, *v = line.split()
        if key == "calibration":
            out["per_tick"] = int(v[0]) / int(v[1])
        elif key == "block":
            out["block"] = int(v[0])
        elif key == "preset":
            out["preset"] = [float(x) for x in v]
        elif key == "set":
            out["set"][int(v[0])] = (float(v[1]), float(v[2]), int(v[3]), int(v[4]))
        elif key == "cost":
            out["cost"][(int(v[0]), v[1], v[2])] = int(v[3])
        elif key == "memory":
            out["memory"][(int(v[0]), v[1])] = (int(v[2]), int(v[3]))
        elif key == "record":
            out["record"].setdefault((int(v[0]), v[1]), {})[int(v[2])] = (
                float(v[3]),
                float(v[4]),
            )
        elif key == "uart":
            out["uart"] = (int(v[0]), v[1], int(v[2]))
        elif key in ("error", "panic"):
            out["errors"].append(line)
    return out


def _host(
    fs: float, f: float, n: int, codes: np.ndarray, kernel: str, preset: list, block: int
) -> dict:
    """The host twin: the firmware's loop (``PipelineConfig::seed_loop``, as it printed
    it) with the same kernel, in the host build of the core, fed in the same blocks."""
    from selfsense import CalibrationMap
    from selfsense.board import resolve
    from selfsense.pipeline import build_pipeline, records

    kp, ki, kd, out_min, out_max, cutoff, c0, c1 = preset
    b = resolve("seed")
    p = build_pipeline(
        f,
        fs,
        n,
        circuit=b.circuit,
        supply=b.supply,
        window="rect",
        algorithm=kernel,
        calibration=CalibrationMap.polynomial([c0, c1]),
        filter_cutoff=cutoff,
        pid=dict(kp=kp, ki=ki, kd=kd, out_min=out_min, out_max=out_max),
    )
    p.setpoint = 0.02
    parts = [
        p.process(np.ascontiguousarray(codes[i : i + block])) for i in range(0, len(codes), block)
    ]
    return records(np.concatenate(parts))


def _flash(elf: str) -> dict[str, int]:
    """Section sizes of the firmware image, bytes (readelf reads any ELF)."""
    text = subprocess.run(
        ["readelf", "-S", "-W", elf], check=True, capture_output=True, text=True
    ).stdout
    sizes = {}
    for line in text.splitlines():
        parts = line.replace("[ ", "[").split()
        if len(parts) > 6 and parts[0].startswith("[") and parts[1].startswith("."):
            sizes[parts[1]] = int(parts[5], 16)
    return sizes


def check(vec: str, runs: list[str], serial: str | None, json_out: str | None) -> int:
    """``runs``: ELF, output, ELF, output... of each machine."""
    if len(runs) % 2:
        print("check: give an ELF and an output for each machine")
        return 2
    sets = _read(vec)
    failed: list[str] = []
    elves = {Path(o).stem: e for e, o in zip(runs[::2], runs[1::2], strict=True)}
    parsed = {Path(r).stem: _parse(r) for r in runs[1::2]}
    for name, p in parsed.items():
        failed += [f"{name}: {e}" for e in p["errors"]]
        if "preset" not in p or "per_tick" not in p or "block" not in p:
            failed.append(f"{name}: incomplete output")
    if failed:
        print("\n".join(failed))
        return 1
    preset, block = next(iter(parsed.values()))["preset"], next(iter(parsed.values()))["block"]
    host = {
        (k, kern): _host(fs, f, n, codes, kern, preset, block)
        for k, (fs, f, n, _w, codes) in enumerate(sets)
        for kern in KERNELS
    }
    rows, results = [], []
    for name, p in parsed.items():
        for k, (fs, f, n, windows, _codes) in enumerate(sets):
            pairs = n * windows
            for kern in KERNELS:
                rec = p["record"].get((k, kern), {})
                h, ref = host[(k, kern)], host[(k, "iq")]
                if len(rec) != windows or len(h["ca"]) != windows:
                    failed.append(f"{name} set {k} {kern}: {len(rec)} of {windows} windows")
                    continue
                ca = np.array([rec[i][0] for i in range(windows)])
                cmd = np.array([rec[i][1] for i in range(windows)])
                twin = float(np.max(np.abs(ca / h["ca"] - 1)))
                twin_cmd = float(np.max(np.abs(cmd - h["command"])))
                prec = float(np.max(np.abs(ca / ref["ca"] - 1)))
                prec_cmd = float(np.max(np.abs(cmd - ref["command"])))
                cost = {s: p["cost"][(k, kern, s)] * p["per_tick"] for s in _STAGES}
                heap, stack = p["memory"][(k, kern)]
                r = {
                    "machine": name,
                    "fs": fs,
                    "f": f,
                    "N": n,
                    "kernel": kern,
                    "twin_ca_rel": twin,
                    "twin_command_abs": twin_cmd,
                    "f64_ca_rel": prec,
                    "f64_command_abs": prec_cmd,
                    "per_pair": {s: cost[s] / pairs for s in ("detector", "pipeline")},
                    "per_window": {s: cost[s] / windows for s in ("solve", "control")},
                    "heap_bytes": heap,
                    "stack_bytes": stack,
                    "board": BOARDS[name][0],
                    "cpu_percent": 100 * fs * cost["pipeline"] / pairs / BOARDS[name][1],
                }
                results.append(r)
                rows.append(r)
                # the same kernel and the same IEEE arithmetic (soft f64, the FPU's f32,
                # exact integers): the host twin's bits
                if twin != 0.0 or twin_cmd != 0.0:
                    failed.append(
                        f"{name} set {k} {kern}: differs from the host twin by {twin:.2e}"
                    )
                if prec > CA_GOAL:
                    failed.append(f"{name} set {k} {kern}: Ca {prec:.2e} from f64 (> {CA_GOAL:g})")
    _table(rows)
    flash = {m: _flash(e) for m, e in elves.items()}
    for m, sec in flash.items():
        print(
            f"\n{m} image: .text {sec.get('.text', 0)} B (the pipeline, all three kernels, "
            f"the test harness), .rodata {sec.get('.rodata', 0)} B (of which the test "
            f"vectors {Path(vec).stat().st_size} B), .data + .bss "
            f"{sec.get('.data', 0) + sec.get('.bss', 0)} B (the 1 MiB heap arena included)"
        )
    if serial:
        failed += _check_serial(serial, parsed, host)
    if json_out:
        Path(json_out).write_text(json.dumps({"runs": results, "flash": flash}, indent=1))
    if failed:
        print("\n".join(failed))
        return 1
    return 0


_STAGES = ("detector", "solve", "control", "pipeline")


def _table(rows: list[dict]) -> None:
    print(
        "| machine | settings | kernel | Ca vs host twin | Ca vs host f64 | "
        "detector /pair | solve /window | control /window | pipeline /pair | "
        "CPU of the board | heap B | stack B |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['machine']} | {r['fs'] / 1e3:g} kHz, {r['f'] / 1e3:g} kHz, N = {r['N']} "
            f"| {r['kernel']} | {r['twin_ca_rel']:.1e} | {r['f64_ca_rel']:.1e} "
            f"| {r['per_pair']['detector']:.1f} | {r['per_window']['solve']:.0f} "
            f"| {r['per_window']['control']:.0f} | {r['per_pair']['pipeline']:.1f} "
            f"| {r['cpu_percent']:.2f} % ({r['board']}) | {r['heap_bytes']} | {r['stack_bytes']} |"
        )


def _check_serial(path: str, parsed: dict, host: dict) -> list[str]:
    """The records ``selfsense estimate --serial`` read from the emulated UART."""
    from selfsense.io import load

    got = load(path)
    p = next(iter(parsed.values()))
    k, kern, frames = p["uart"]
    want = np.asarray(host[(k, kern)]["ca"], dtype=np.float32).astype(np.float64)
    ca = np.asarray(got["ca"])
    print(
        f"\nserial: {len(ca)} estimates read by `selfsense estimate --serial` from the "
        f"emulated UART ({frames} frames sent, vector {k}, {kern})"
    )
    if len(ca) != frames or len(ca) != len(want):
        return [f"serial: {len(ca)} estimates read, {frames} sent"]
    if not np.array_equal(ca, want):
        worst = float(np.max(np.abs(ca / want - 1)))
        return [f"serial: Ca differs from the host twin's float32 by {worst:.2e}"]
    print("serial: every Ca equals the host twin's, rounded to float32")
    return []


def docs(path: str) -> None:
    """The precision, cost and memory tables of ``docs/mcu.md`` from ``check``'s JSON."""
    d = json.loads(Path(path).read_text())
    runs = d["runs"]
    core = {"cortex-m4": "M4", "cortex-m7": "M7"}

    def setting(r: dict) -> str:
        return f"{r['fs'] / 1e3:g} kHz, N = {r['N']}" if r["fs"] < 1e6 else f"1 MHz, N = {r['N']}"

    print(
        "| kernel | "
        + " | ".join(f"N = {n}" if fs < 1e6 else f"1 MHz, N = {n}" for fs, _f, n, _w in SETS)
        + " | goal |"
    )
    print("|---|" + "---:|" * (len(SETS) + 1))
    for kern in KERNELS[1:]:
        cells = [
            next(
                f"{r['f64_ca_rel']:.1e}"
                for r in runs
                if r["kernel"] == kern and r["N"] == n and r["fs"] == fs
            )
            for fs, _f, n, _w in SETS
        ]
        print(f"| `{kern}` | " + " | ".join(cells) + f" | ≤ {CA_GOAL:.0e} |".replace("e-0", "e-"))
    print()
    print(
        "| core | settings | kernel | detector /pair | solve /window | control /window "
        "| pipeline /pair | CPU |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for r in runs:
        print(
            f"| {core[r['machine']]} | {setting(r)} | `{r['kernel']}` "
            f"| {r['per_pair']['detector']:.1f} | {r['per_window']['solve']:.0f} "
            f"| {r['per_window']['control']:.0f} | {r['per_pair']['pipeline']:.1f} "
            f"| {r['cpu_percent']:.2f} % |"
        )
    print()
    print("| settings | " + " | ".join(f"`{k}` heap" for k in KERNELS) + " | stack (M4 / M7) |")
    print("|---|" + "---:|" * (len(KERNELS) + 1))
    for fs, _f, n, _w in sorted(SETS, key=lambda s: s[2]):
        mine = [r for r in runs if r["N"] == n and r["fs"] == fs]
        heaps = [next(r["heap_bytes"] for r in mine if r["kernel"] == k) for k in KERNELS]
        st = {m: [r["stack_bytes"] for r in mine if r["machine"] == m] for m in core}
        stacks = " / ".join(f"{min(v)}-{max(v)} B" for v in st.values())
        print(f"| N = {n} | " + " | ".join(f"{h} B" for h in heaps) + f" | {stacks} |")
    print()
    print("| image | `.text` | `.rodata` |")
    print("|---|---:|---:|")
    for m, sec in d["flash"].items():
        print(f"| {core[m]} firmware | {sec.get('.text', 0)} B | {sec.get('.rodata', 0)} B |")


if __name__ == "__main__":
    if sys.argv[1:2] == ["vector"]:
        vector(sys.argv[2])
        sys.exit(0)
    if sys.argv[1:2] == ["docs"]:
        docs(sys.argv[2])
        sys.exit(0)
    if sys.argv[1:2] == ["check"]:
        import argparse

        ap = argparse.ArgumentParser(prog="mcu.py check")
        ap.add_argument("vector")
        ap.add_argument("runs", nargs="+", help="ELF and output of each machine")
        ap.add_argument("--serial")
        ap.add_argument("--json")
        a = ap.parse_args(sys.argv[2:])
        sys.exit(check(a.vector, a.runs, a.serial, a.json))
    sys.exit(__doc__)
