"""Cost of the health monitor on the fused pipeline: 2 s of the upgrade board (1 MHz, 10 kHz
tone, 1000-sample Hann windows, int16 codes from the simulator), best of 5, with and without
``health=HealthConfig()``.

Usage: ``python benches/bench_health.py``
"""

import time

import numpy as np
from selfsense.health import HealthConfig
from selfsense.sim import faults


def main() -> None:
    s = faults.clean("upgrade", 2.0, seed=1)
    codes = np.ascontiguousarray(s.codes.astype(np.int16))
    for label, kw in (("off", {}), ("on", dict(health=HealthConfig()))):
        best = float("inf")
        for _ in range(5):
            p = s.pipeline(**kw)
            t0 = time.perf_counter()
            p.process(codes)
            best = min(best, time.perf_counter() - t0)
        print(
            f"health {label}: {len(codes) / best / 1e6:.1f} M frames/s ({best * 1e9 / len(codes):.2f} ns/frame)"
        )


if __name__ == "__main__":
    main()
