"""The CI-sized soak: 5e7 two-channel int16 frames (50 s of a 1 MHz ADC)
through the fused pipeline in odd-sized chunks, with ``benches/soak_pipeline.py``; the
capacitance error and the resident memory must not drift. The full 1e9-frame run and its
figures are in ``docs/reliability.md``."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

SOAK = Path(__file__).resolve().parents[1] / "benches" / "soak_pipeline.py"


def load():
    spec = importlib.util.spec_from_file_location("soak_pipeline", SOAK)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


def test_short_soak_neither_error_nor_memory_drifts():
    soak = load()
    res = soak.run(50_000_000, segments=25, noise=2.0, seed=1)
    v = soak.verdict(res, err_drift=0.05, rss_growth=4 * 2**20)
    assert res.windows == 50_000 and res.bad_windows == 0 and len(res.at) == 25
    # the estimator's noise: 2 codes RMS on Vm over 1000-sample windows gives ~4e-5
    # relative (measured 3.8e-5 over 1e9 frames); a broken solve or a phase slip is far above
    assert 1e-5 < v["err_rms_mean"] < 1e-4, v
    assert v["err_abs_max"] < 1e-3, v
    # no drift: the fitted change over the run is below 5 % of the error itself
    assert abs(v["err_rms_change_over_run"]) < 0.05 * v["err_rms_mean"], v
    assert abs(v["err_mean_change_over_run"]) < 0.05 * v["err_rms_mean"], v
    # no leak: later RSS peaks within 4 MiB of the earlier ones
    assert v["rss_growth_after_warmup"] < 4 * 2**20, v
    assert v["pass"]
