"""The seed's Fig. 7d experiment, with a table of our metrics beside the paper's.

One call runs the three references of Fig. 7d through :class:`~selfsense.control.ClosedLoop`
(steps 4 → 16 → 24 → 16 → 4 mm with 5 s holds; a 3 mm/s ramp 4 → 24 → 4 mm; one cycle of a
0.2 Hz sine 14 ± 10 mm) and computes the paper's metrics from the plant's *true*
displacement (as the paper did with its laser).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from selfsense.control.loop import ClosedLoop, LoopConfig, LoopResult
from selfsense.control.metrics import sine_lag, step_info, tracking_error
from selfsense.control.references import sine, steps

#: The seed's reported closed-loop figures (Fig. 7d and text).
PAPER = {
    "rise 4→16 mm (ms)": 267.0,
    "rise 16→24 mm (ms)": 100.0,
    "fall 16→4 mm (ms)": 340.0,
    "fall 24→16 mm (ms)": 120.0,
    "steady-state error 16 mm (%)": 1.00,
    "steady-state error 24 mm (%)": 1.70,
    "ramp error, rising (%)": 3.97,
    "ramp error, falling (%)": 3.56,
    "sine lag (deg)": 7.92,
}

HOLD = 5.0
LEVELS = (0.004, 0.016, 0.024, 0.016, 0.004)


def triangle(t: np.ndarray, start=0.004, end=0.024, rate=0.003, hold=2.0) -> np.ndarray:
    """Hold, ramp up at ``rate`` m/s, hold, ramp down, hold (the seed's ramp, both ways)."""
    t = np.asarray(t, float)
    d = (end - start) / rate
    up = np.clip((t - hold) / d, 0, 1)
    down = np.clip((t - 2 * hold - d) / d, 0, 1)
    return start + (end - start) * (up - down)


@dataclass
class Fig7dResult:
    """Runs and metrics of the Fig. 7d experiment.

    Attributes
    ----------
    steps, ramp, sine : LoopResult
        The three runs.
    metrics : dict of str to float
        Ours, keyed like :data:`PAPER`.
    reasons : dict of str to str
        Why a metric is NaN.
    """

    steps: LoopResult
    ramp: LoopResult
    sine: LoopResult
    metrics: dict[str, float]
    reasons: dict[str, str] = field(default_factory=dict)

    def table(self) -> str:
        """Markdown table: metric, ours, paper."""
        rows = ["| metric | selfsense (simulated) | seed paper |", "|---|---:|---:|"]
        for k, p in PAPER.items():
            v = self.metrics.get(k, math.nan)
            why = f" ({self.reasons[k]})" if k in self.reasons else ""
            rows.append(f"| {k} | {v:.2f}{why} | {p:.2f} |")
        return "\n".join(rows)


def step_metrics(
    res: LoopResult, levels=LEVELS, hold=HOLD
) -> tuple[dict[str, float], dict[str, str]]:
    """The paper's step metrics from a staircase run (true displacement)."""
    out, why = {}, {}
    names = {
        (0.004, 0.016): "rise 4→16 mm (ms)",
        (0.016, 0.024): "rise 16→24 mm (ms)",
        (0.024, 0.016): "fall 24→16 mm (ms)",
        (0.016, 0.004): "fall 16→4 mm (ms)",
    }
    sse = {}
    for i in range(1, len(levels)):
        a, b = levels[i - 1], levels[i]
        m = (res.t >= i * hold) & (res.t < (i + 1) * hold)
        info = step_info(res.t[m], res.displacement[m], a, b)
        key = names.get((a, b))
        if key:
            out[key] = info.rise_time * 1e3
            if "rise_time" in info.reasons:
                why[key] = info.reasons["rise_time"]
        if b in (0.016, 0.024) and b > a:
            sse[b] = info.steady_state_error
    out["steady-state error 16 mm (%)"] = sse.get(0.016, math.nan)
    out["steady-state error 24 mm (%)"] = sse.get(0.024, math.nan)
    return out, why


def run_fig7d(
    config: LoopConfig | None = None,
    calibration_form: str = "monotone",
    seed: int = 0,
    progress=None,
    board=None,
) -> Fig7dResult:
    """Run the whole Fig. 7d experiment (about 50 s of plant time).

    Parameters
    ----------
    config : LoopConfig, optional
        The board and loop settings (default: ``LoopConfig(board=board)``, on the seed
        board the seed's 40 kHz / 1 kHz / 90 Hz).
    calibration_form : str
        Form of the Ca → displacement calibration fitted first (the seed used ``"poly2"``;
        the HASEL's saturating C(x) is better served by ``"monotone"``).
    seed : int
        Noise seed.
    progress : callable, optional
        Called with the name of each finished stage (calibration, steps, ramp, sine).
    board : Board, str, path-like or mapping, optional
        The set-up (:func:`selfsense.board.resolve`), instead of ``config.board``.

    Returns
    -------
    Fig7dResult
    """
    done = progress or (lambda stage: None)
    loop = ClosedLoop(config, board=board)
    loop.calibrate(form=calibration_form, seed=seed + 1)
    done("calibration")
    st = loop.run(lambda t: steps(t, LEVELS, HOLD), duration=HOLD * len(LEVELS), seed=seed + 2)
    done("steps")
    d_ramp = (0.024 - 0.004) / 0.003
    rp = loop.run(lambda t: triangle(t), duration=2 * d_ramp + 6.0, seed=seed + 3)
    done("ramp")
    sn = loop.run(lambda t: sine(t), duration=9.0, seed=seed + 4)
    done("sine")
    metrics, why = step_metrics(st)
    up = (rp.t >= 2.0) & (rp.t < 2.0 + d_ramp)
    down = (rp.t >= 4.0 + d_ramp) & (rp.t < 4.0 + 2 * d_ramp)
    metrics["ramp error, rising (%)"] = tracking_error(rp.displacement[up], rp.reference[up])
    metrics["ramp error, falling (%)"] = tracking_error(rp.displacement[down], rp.reference[down])
    cyc = (sn.t >= 2.0) & (sn.t < 7.0)
    metrics["sine lag (deg)"] = sine_lag(sn.t[cyc], sn.displacement[cyc], sn.reference[cyc], 0.2)
    return Fig7dResult(st, rp, sn, metrics, why)


def plot_fig7d(
    result: Fig7dResult, path: str, title: str = "Closed loop through self-sensing (simulated)"
) -> None:
    """A figure like the seed's Fig. 7d: reference, true and self-sensed displacement."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(13, 3.6), sharey=True)
    for ax, (name, r) in zip(
        axes, [("steps", result.steps), ("ramp", result.ramp), ("sine", result.sine)], strict=True
    ):
        ax.plot(r.t, r.reference * 1e3, "k--", lw=1, label="reference")
        ax.plot(r.t, r.displacement * 1e3, lw=1.5, label="true displacement")
        ax.plot(r.t, r.estimate * 1e3, lw=1, alpha=0.8, label="self-sensed (filtered)")
        ax.set_title(name)
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("displacement (mm)")
    axes[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
