"""The host's side of the firmware run (``scripts/mcu.sh``): write the test vector, and
check what the emulated MCU printed against the host pipeline on the same codes.

    python scripts/mcu.py vector OUT.bin             # the ADC codes the firmware embeds
    python scripts/mcu.py check VECTOR.bin RUN.out...  # compare, print the cost table

The vector: the seed board's network (forward model) at 40 kHz with a 1 kHz tone, 20
windows of 400 samples, Ca swept 200 ± 60 pF; codes are 1000 × the network volts (the
firmware runs without a chain, as the host twin does).
"""

from __future__ import annotations

import struct
import sys
from pathlib import Path

import numpy as np

FS, F, N, WINDOWS = 40e3, 1e3, 400, 20


def vector(path: str) -> None:
    from selfsense.board import resolve
    from selfsense.solve import forward

    b = resolve("seed")
    cas = 200e-12 + 60e-12 * np.sin(np.linspace(0, 3, WINDOWS))
    blocks = []
    for w, ca in enumerate(cas):
        vm = complex(forward(ca, b.circuit, b.supply, F, 12.0).vm)
        e = np.exp(2j * np.pi * F / FS * np.arange(w * N, (w + 1) * N))
        blocks.append(np.stack([np.round(12_000 * e.real), np.round(1000 * (vm * e).real)], 1))
    codes = np.concatenate(blocks).astype("<i2")
    Path(path).write_bytes(struct.pack("<ddII", FS, F, N, WINDOWS) + codes.tobytes())


def _read(path: str) -> tuple[np.ndarray, int]:
    raw = Path(path).read_bytes()
    fs, f, n, windows = struct.unpack_from("<ddII", raw)
    codes = np.frombuffer(raw, dtype="<i2", offset=24).reshape(-1, 2)
    assert (fs, f, n, windows) == (FS, F, N, WINDOWS) and len(codes) == n * windows
    return codes, n


def _host(codes: np.ndarray, n: int) -> np.ndarray:
    """The host pipeline of the firmware's configuration (f64), records per window."""
    from selfsense.board import resolve
    from selfsense.pipeline import build_pipeline

    b = resolve("seed")
    p = build_pipeline(
        F,
        FS,
        n,
        circuit=b.circuit,
        supply=b.supply,
        window="rect",
        filter_cutoff=50.0,
        pid=dict(kp=4.5e4, ki=9e5, kd=1e3, out_min=0.0, out_max=6000.0),
    )
    return p.process(np.ascontiguousarray(codes))


def check(vec: str, runs: list[str]) -> int:
    codes, n = _read(vec)
    host = _host(codes, n)
    failed = 0
    print(
        "| machine | Ca max rel. error vs host f64 | command max abs. error (V) | instructions per ADC pair |"
    )
    print("|---|---:|---:|---:|")
    for run in runs:
        ca, cmd, per_tick, ticks, pairs = {}, {}, None, None, None
        for line in Path(run).read_text().splitlines():
            key, *v = line.split()
            if key == "ca":
                ca[int(v[0])] = float(v[1])
            elif key == "command":
                cmd[int(v[0])] = float(v[1])
            elif key == "calibration":
                per_tick = int(v[0]) / int(v[1])
            elif key == "ticks":
                pairs, ticks = int(v[0]), int(v[1])
            elif key in ("error", "panic"):
                print(f"{run}: {line}")
                failed += 1
        m = len(host)
        if len(ca) != m or per_tick is None or ticks is None or pairs is None:
            print(f"{run}: incomplete output ({len(ca)} of {m} windows)")
            failed += 1
            continue
        got = np.array([ca[i] for i in range(m)])
        rel = float(np.max(np.abs(got / host["ca"] - 1)))
        dcmd = float(np.max(np.abs(np.array([cmd[i] for i in range(m)]) - host["command"])))
        per_pair = ticks * per_tick / pairs
        print(f"| {Path(run).stem} | {rel:.2e} | {dcmd:.2e} | {per_pair:.0f} |")
        if rel > 1e-9:  # the same f64 arithmetic (soft float on the MCU): rounding only
            print(f"{run}: Ca differs from the host by {rel:.2e} (> 1e-9)")
            failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["vector"]:
        vector(sys.argv[2])
        sys.exit(0)
    if sys.argv[1:2] == ["check"]:
        sys.exit(check(sys.argv[2], sys.argv[3:]))
    sys.exit(__doc__)
