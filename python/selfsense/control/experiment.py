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

from selfsense._markdown import table as markdown
from selfsense.control.loop import ClosedLoop, LoopConfig, LoopResult
from selfsense.control.metrics import StepInfo, sine_lag, step_info, tracking_error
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


def step_table(res: LoopResult, levels=LEVELS, hold=HOLD) -> list[StepInfo]:
    """Every step of a staircase run, the first approach from rest included.

    Parameters
    ----------
    res : LoopResult
        The run (its true displacement is scored).
    levels : sequence of float
        The staircase's levels, m, each held for ``hold``.
    hold : float
        Hold per level, s.

    Returns
    -------
    list of StepInfo
        One per level the run reaches: the step into it (for the first, from the
        displacement at the start; a hold without step metrics when the run starts within
        2 % of the staircase's range of it), its rise/fall time, overshoot, undershoot,
        settling time and the steady-state error at that level.
    """
    out = []
    spread = max(levels) - min(levels)
    for i, b in enumerate(levels):
        if i * hold >= res.t[-1]:
            break
        a = levels[i - 1] if i else float(res.displacement[0])
        if i == 0 and abs(a - b) <= 0.02 * spread:
            a = b  # the run starts at its first level: a hold, not a step
        m = (res.t >= i * hold) & (res.t < (i + 1) * hold)
        out.append(step_info(res.t[m], res.displacement[m], a, b))
    return out


def _step_name(info: StepInfo) -> str:
    way = "rise" if info.end > info.start else "fall"
    return f"{way} {info.start * 1e3:.0f}→{info.end * 1e3:.0f} mm"


def step_metrics(
    res: LoopResult, levels=LEVELS, hold=HOLD
) -> tuple[dict[str, float], dict[str, str]]:
    """The paper's step metrics (keyed like :data:`PAPER`) from a staircase run.

    Every step's full metrics are :func:`step_table`'s; this picks the ones the paper
    reports: the rise/fall times (ms) and the steady-state error at 16 and 24 mm reached
    from below (%), with the reason wherever one is NaN.
    """
    out: dict[str, float] = {}
    why: dict[str, str] = {}
    sse: dict[float, float] = {}
    for info in step_table(res, levels, hold)[1:]:
        key = f"{_step_name(info)} (ms)"
        if key in PAPER:
            out[key] = info.rise_time * 1e3
            if "rise_time" in info.reasons:
                why[key] = info.reasons["rise_time"]
        if info.end > info.start:
            sse.setdefault(info.end, info.steady_state_error)
    out["steady-state error 16 mm (%)"] = sse.get(0.016, math.nan)
    out["steady-state error 24 mm (%)"] = sse.get(0.024, math.nan)
    return out, why


def step_rows(infos: list[StepInfo]) -> list[list[str]]:
    """Table rows (step, rise/fall, overshoot, undershoot, settling, steady-state error)
    for :func:`step_table`'s steps; NaN shows as ``—`` (the reason follows in the JSON)."""

    def f(v: float, scale: float, fmt: str) -> str:
        return "—" if math.isnan(v) else format(v * scale, fmt)

    return [
        [
            (
                f"{'hold at' if i.start == i.end else 'approach to'} {i.end * 1e3:.0f} mm"
                if k == 0
                else _step_name(i)
            ),
            f(i.rise_time, 1e3, ".0f"),
            f(i.overshoot, 1.0, ".1f"),
            f(i.undershoot, 1.0, ".1f"),
            f(i.settling_time, 1e3, ".0f"),
            f(i.steady_state_error, 1.0, ".2f"),
        ]
        for k, i in enumerate(infos)
    ]


#: Header of :func:`step_rows`.
STEP_HEADER = [
    "step",
    "rise/fall 10-90 % (ms)",
    "overshoot (%)",
    "undershoot (%)",
    "settling 2 % (ms)",
    "steady-state error (%)",
]


def ramp_metrics(res: LoopResult, start=0.004, end=0.024, rate=0.003, hold=2.0) -> dict:
    """RMS tracking error of :func:`triangle`'s rising and falling ramps, % of the range
    (the seed's ramp metric), and the largest error on either, m."""
    d = (end - start) / rate
    up = (res.t >= hold) & (res.t < hold + d)
    down = (res.t >= 2 * hold + d) & (res.t < 2 * hold + 2 * d)
    err = res.displacement - res.reference
    return {
        "ramp_rising_error_pct": tracking_error(res.displacement[up], res.reference[up]),
        "ramp_falling_error_pct": tracking_error(res.displacement[down], res.reference[down]),
        "ramp_max_error_m": float(np.max(np.abs(err[up | down])))
        if np.any(up | down)
        else math.nan,
    }


def sine_metrics(res: LoopResult, f: float = 0.2, start: float = 2.0, cycles: int = 1) -> dict:
    """Phase lag (deg), amplitude ratio and RMS error (% of the range) of a sine run over
    ``cycles`` whole periods from ``start`` s."""
    cyc = (res.t >= start) & (res.t < start + cycles / f)
    t, y, r = res.t[cyc], res.displacement[cyc], res.reference[cyc]
    basis = np.stack([np.cos(2 * np.pi * f * t), np.sin(2 * np.pi * f * t), np.ones_like(t)], 1)
    amp = [float(np.hypot(*np.linalg.lstsq(basis, v, rcond=None)[0][:2])) for v in (y, r)]
    return {
        "sine_lag_deg": sine_lag(t, y, r, f),
        "sine_amplitude_ratio": amp[0] / amp[1] if amp[1] else math.nan,
        "sine_error_pct": tracking_error(y, r),
    }


def paper_comparison(metrics: dict[str, float]) -> list[dict]:
    """Ours beside the paper's, metric by metric, and whether ours is worse (every one of
    the paper's metrics is better when lower; ``worse`` is ``None`` where ours is NaN)."""
    rows = []
    for k, p in PAPER.items():
        v = metrics.get(k, math.nan)
        rows.append(
            {"metric": k, "selfsense": v, "paper": p, "worse": None if math.isnan(v) else v > p}
        )
    return rows


#: Header of :func:`paper_rows`.
PAPER_HEADER = ["metric", "selfsense (simulated)", "seed paper", "ours worse"]


def paper_rows(metrics: dict[str, float], reasons: dict[str, str]) -> list[list[str]]:
    """Table rows of :func:`paper_comparison` for the metrics given (the reason beside a
    NaN; ``yes`` where ours is worse, ``—`` where ours is NaN)."""
    return [
        [
            r["metric"],
            f"{r['selfsense']:.2f}"
            + (f" ({reasons[r['metric']]})" if r["metric"] in reasons else ""),
            f"{r['paper']:.2f}",
            {None: "—", True: "yes", False: ""}[r["worse"]],
        ]
        for r in paper_comparison(metrics)
        if r["metric"] in metrics
    ]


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
    step_table : list of StepInfo
        Every step's full metrics (:func:`step_table`).
    ramp_metrics, sine_metrics : dict
        :func:`ramp_metrics`, :func:`sine_metrics` of the ramp and sine runs.
    """

    steps: LoopResult
    ramp: LoopResult
    sine: LoopResult
    metrics: dict[str, float]
    reasons: dict[str, str] = field(default_factory=dict)
    step_table: list[StepInfo] = field(default_factory=list)
    ramp_metrics: dict[str, float] = field(default_factory=dict)
    sine_metrics: dict[str, float] = field(default_factory=dict)

    def table(self) -> str:
        """Markdown tables: ours beside the paper's (with where ours is worse), then every
        step's full metrics, then the ramp and sine errors."""
        out = markdown(PAPER_HEADER, paper_rows(self.metrics, self.reasons))
        if self.step_table:
            out += "\n\nevery step (true displacement):\n\n" + markdown(
                STEP_HEADER, step_rows(self.step_table)
            )
        extra = {**self.ramp_metrics, **self.sine_metrics}
        if extra:
            out += "\n\n" + "\n".join(f"{k}: {v:.4g}" for k, v in extra.items())
        return out

    def as_dict(self) -> dict:
        """Everything, for ``--json``: the paper comparison, every step (units in the keys),
        the ramp and sine metrics and the reasons for NaN."""
        return {
            "metrics": self.metrics,
            "reasons": self.reasons,
            "paper_comparison": paper_comparison(self.metrics),
            "steps": [i.as_dict() for i in self.step_table],
            "ramp": self.ramp_metrics,
            "sine": self.sine_metrics,
        }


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
    ramp = ramp_metrics(rp)
    sin = sine_metrics(sn)
    metrics["ramp error, rising (%)"] = ramp["ramp_rising_error_pct"]
    metrics["ramp error, falling (%)"] = ramp["ramp_falling_error_pct"]
    metrics["sine lag (deg)"] = sin["sine_lag_deg"]
    return Fig7dResult(st, rp, sn, metrics, why, step_table(st), ramp, sin)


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


def plot_run(res: LoopResult, path: str, title: str = "closed loop") -> None:
    """One run in one panel: reference, true and self-sensed displacement (mm) against
    time (s), the legend outside the data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    ax.plot(res.t, res.reference * 1e3, "k--", lw=1, label="reference")
    ax.plot(res.t, res.displacement * 1e3, lw=1.5, label="true displacement")
    ax.plot(res.t, res.estimate * 1e3, lw=1, alpha=0.8, label="self-sensed (filtered)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("displacement (mm)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
