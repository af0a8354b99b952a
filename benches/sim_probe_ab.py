"""A/B timing of two or more `sim_probe` builds on a host whose speed drifts.

    python benches/sim_probe_ab.py REPS SAMPLES BIN [BIN ...]

runs `BIN 1 0 SAMPLES 1` (the simulator benchmark's default case: one substep, tones
exact, quiet) for every binary, REPS times, alternating the order each round, and prints
percentiles of the M samples/s each run reports. Short interleaved runs see the same host
conditions, so the percentiles compare builds where single runs do not. Build a binary
with `cargo build --release -p selfsense-core --example sim_probe` and copy
`target/release/examples/sim_probe` aside per build.
"""

import subprocess
import sys


def main(argv):
    if len(argv) < 4:
        sys.exit(__doc__)
    reps, n, bins = int(argv[1]), argv[2], argv[3:]
    res = {b: [] for b in bins}
    for r in range(reps):
        for b in bins if r % 2 == 0 else bins[::-1]:
            out = subprocess.run([b, "1", "0", n, "1"], capture_output=True, text=True, check=True)
            res[b].append(float(out.stdout.split()[4]))
    for b in bins:
        v = sorted(res[b])

        def q(f, v=v):
            return v[min(len(v) - 1, int(f * len(v)))]

        print(f"{b:28s} p50 {q(0.5):6.2f}  p75 {q(0.75):6.2f}  p90 {q(0.9):6.2f}  max {v[-1]:6.2f}")


if __name__ == "__main__":
    main(sys.argv)
