"""Fit a calibration from a sensed-capacitance recording and a displacement recording made
by independent instruments, or score a saved one on another recording.

The files are read as they are: CSV or Excel (.xlsx); the layout is recognised (the
authors' ``value,time`` files, their Trek laser ``time,mm,V`` files, Keyence exports with a
header block and no time column, an Excel ``time,value`` sheet) and printed, or given with
``--cap-columns``/``--laser-columns`` or ``--cap-layout``/``--laser-layout``. Out-of-range
codes (``+-999.999``), terminator rows, NaN rows and repeated time stamps are dropped and
counted. A ``selfsense.io`` recording (``.npz`` or ``# selfsense-recording`` CSV) works too.

The two streams are aligned (refusing when the lag is ambiguous or the start of actuation
disagrees with the correlation, unless ``--force``), paired, and every form is scored by
blocked cross-validation on the same held-out points; the chosen form and why, R² and
NRMSE in-sample and held-out, the lag, the alignment method and confidence and any warnings
are printed (and in ``--json``) and stored in the calibration JSON. A recording that cannot
calibrate (too little motion or capacitance change against noise, held-out R² below
``--min-r2``) exits 1 with the reason and writes no map, unless ``--force``.

``--evaluate MAP`` scores a saved map on the two recordings instead (held-out by
construction); ``--rezero offset`` (or ``gain``) refits one offset (and a gain) and writes
the re-zeroed map to ``-o``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import numpy as np

from selfsense.cli import _args
from selfsense.cli._output import FIGURE_SUFFIXES, check_output, emit, save_figure, table

HELP = "capacitance + displacement recordings (aligned automatically) -> calibration JSON, report, plot"
EXIT_REFUSED = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "capacitance", help="sensed input: CSV/.xlsx as recorded, or a recording (t, ca)"
    )
    p.add_argument("displacement", help="truth: CSV/.xlsx as recorded, or a recording (t, x)")
    p.add_argument(
        "-o",
        "--output",
        default="calibration.json",
        help="calibration JSON (default calibration.json)",
    )
    p.add_argument(
        "--form",
        default="auto",
        help="'auto' (held-out choice), 'poly1'..'poly8', 'exponential', 'monotone', 'hysteresis'",
    )
    p.add_argument(
        "--cap-unit",
        default=None,
        choices=["F", "nF", "pF", "fF", "arbitrary"],
        help="unit of the capacitance column, carried by the map (default: the unit of a "
        "selfsense recording's column, else arbitrary, a board's DFT output; estimate refuses "
        "an arbitrary-unit map for its Ca in F)",
    )
    for who, what in (("cap", "capacitance"), ("laser", "displacement")):
        p.add_argument(
            f"--{who}-columns",
            metavar="V,T",
            help=f"0-based value and time columns of the {what} file ('V,-' for no time column)",
        )
        p.add_argument(
            f"--{who}-layout",
            default="auto",
            help=f"layout of the {what} file: auto, value,time, time,value, time,value,volts, "
            "keyence, value",
        )
        p.add_argument(
            f"--{who}-rate",
            type=_args.positive,
            help=f"sample rate (Hz) of a {what} file without a time column (Keyence: 100 by default)",
        )
    p.add_argument(
        "--displacement-scale",
        type=_args.finite,
        default=1e-3,
        help="multiplies the displacement column to get metres (default 1e-3: mm)",
    )
    p.add_argument("--max-lag", type=_args.positive, help="bound of the lag search, s")
    p.add_argument(
        "--window",
        metavar="LO,HI",
        help="lag search window, s (t_cap = t_laser + lag); negative bounds as --window=-10,10",
    )
    p.add_argument(
        "--no-refine", action="store_true", help="keep the correlation lag (no fit refinement)"
    )
    p.add_argument(
        "--keep-excursions",
        action="store_true",
        help="keep paired points far outside the bulk of either stream",
    )
    p.add_argument(
        "--min-r2",
        type=_args.finite,
        default=0.9,
        help="held-out R² below which the recording is refused",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="accept an ambiguous alignment or a refused recording (warnings; the map is marked)",
    )
    p.add_argument(
        "--evaluate", metavar="MAP", help="score this saved calibration instead of fitting"
    )
    p.add_argument(
        "--rezero",
        choices=["offset", "gain"],
        help="with --evaluate: refit one offset (or offset and gain) and write it to -o",
    )
    p.add_argument("--plot", default="calibration.png", help="figure path ('' for none)")


def _columns(spec: str | None, flag: str) -> tuple[int, int | None] | None:
    if spec is None:
        return None
    parts = [s.strip() for s in spec.split(",")]
    try:
        if len(parts) != 2:
            raise ValueError
        return int(parts[0]), (None if parts[1] in ("-", "", "none") else int(parts[1]))
    except ValueError:
        raise ValueError(
            f"{flag} {spec!r}: give 'VALUE,TIME' column indices, e.g. 0,1 or 2,-"
        ) from None


def _read(path: str, scale: float, name: str, unit: str, columns, layout: str, rate):
    from selfsense.io.tables import read_table

    p = Path(path)
    if p.suffix.lower() == ".npz" or (
        p.suffix.lower() == ".csv"
        and p.read_text(errors="ignore").startswith("# selfsense-recording")
    ):
        from selfsense.io import Recording, load

        r = load(p)
        col = next(c for c in r.columns if c != "t")
        unit = unit or r.units.get(col, "")
        rec = Recording.series(r["t"], np.asarray(r[col], float) * scale, name=name, unit=unit)
        return rec, f"{p.name}: selfsense recording, column {col}, {len(rec)} samples"
    if rate is None and (layout == "keyence" or columns is None and layout == "auto"):
        try:
            return _describe(
                *read_table(p, scale=scale, name=name, unit=unit, columns=columns, layout=layout)
            )
        except ValueError as e:
            if "sample rate" not in str(e):
                raise
            rec, rep = read_table(
                p, scale=scale, name=name, unit=unit, columns=columns, layout=layout, rate=100.0
            )
            return rec, rep.describe() + " (rate not in the file: 100 Hz assumed, give --*-rate)"
    return _describe(
        *read_table(p, scale=scale, name=name, unit=unit, columns=columns, layout=layout, rate=rate)
    )


def _describe(rec, rep):
    return rec, rep.describe()


def _inputs(args):
    cap, cap_txt = _read(
        args.capacitance,
        1.0,
        "capacitance",
        args.cap_unit or "",
        _columns(args.cap_columns, "--cap-columns"),
        args.cap_layout,
        args.cap_rate,
    )
    dis, dis_txt = _read(
        args.displacement,
        args.displacement_scale,
        "displacement",
        "m",
        _columns(args.laser_columns, "--laser-columns"),
        args.laser_layout,
        args.laser_rate,
    )
    from selfsense.calibration import CAPACITANCE_UNITS

    if args.cap_unit is None:
        args.cap_unit = cap.unit if cap.unit in CAPACITANCE_UNITS else "arbitrary"
        cap_txt += f"; capacitance unit {args.cap_unit} (--cap-unit to state it)"
    return cap, dis, [cap_txt, dis_txt]


def _window(spec: str | None):
    if spec is None:
        return None
    try:
        lo, hi = (float(v) for v in spec.split(","))
    except ValueError:
        raise ValueError(f"--window {spec!r}: give LO,HI in s, e.g. -10,10") from None
    return lo, hi


def _refused(args, msg: str) -> int:
    print(f"selfsense {args.command}: refused: {msg}", file=sys.stderr)
    return EXIT_REFUSED


def run(args: argparse.Namespace) -> int:
    from selfsense.align import AlignmentError

    if args.rezero and not args.evaluate:
        raise ValueError("--rezero needs --evaluate MAP (the map to re-zero)")
    check_output(args.output, "-o", (".json",))  # before any work
    check_output(getattr(args, "plot", None), "--plot", FIGURE_SUFFIXES)
    cap, dis, reads = _inputs(args)
    try:
        if args.evaluate:
            return _evaluate(args, cap, dis, reads)
        return _calibrate(args, cap, dis, reads)
    except AlignmentError as e:
        return _refused(args, f"{e} (give --window/--max-lag around the lag, or --force)")


def _calibrate(args, cap, dis, reads) -> int:
    from selfsense.calibration import calibrate_recordings, noise_ratio

    # a motionless recording is refused before any alignment is attempted
    _, _, r_mo = noise_ratio(dis.x)
    _, _, r_in = noise_ratio(cap.x)
    if not args.force and not (r_mo >= 10.0 and r_in >= 10.0):
        what, which, ratio = (
            ("too little motion", "displacement", r_mo)
            if not r_mo >= 10.0
            else ("too little capacitance change", "capacitance", r_in)
        )
        return _refused(
            args,
            f"{what}: the {which}'s range is {ratio:.3g} times its noise (< 10); "
            "nothing to calibrate (--force tries anyway)",
        )
    run_ = calibrate_recordings(
        cap,
        dis,
        form=args.form,
        max_lag=args.max_lag,
        window=_window(args.window),
        refine=not args.no_refine,
        force=args.force,
        trim=not args.keep_excursions,
        min_r2=args.min_r2,
        input_unit=args.cap_unit,
    )
    s = run_.scores
    rows = [
        [
            "lag (s)",
            f"{s['lag_s']:+.3f} ({s['alignment_method']}, confidence {s['alignment_confidence']})",
        ],
        [
            "onset lag (s)",
            f"{s['onset_lag_s']:+.3f}" if np.isfinite(s["onset_lag_s"]) else "not found",
        ],
        ["sign", f"{s['sign']:+d}"],
        ["points", f"{s['points']} ({s['trimmed']} trimmed, {s['dropped_unpaired']} unpaired)"],
        ["form", f"{s['form_name']} ({s['why']})"],
        ["R² in-sample", f"{s['r2']:.4f}"],
        ["NRMSE in-sample", f"{s['nrmse']:.4f}"],
        ["R² held-out", f"{s['r2_heldout']:.4f}"],
        ["NRMSE held-out", f"{s['nrmse_heldout']:.4f}"],
        ["input unit", s["input_unit"]],
        ["input range", f"[{s['input_range'][0]:.6g}, {s['input_range'][1]:.6g}]"],
    ]
    forms = table(
        ["form", "held-out R²", "held-out NRMSE", "params"],
        [
            [r["form"], f"{r['r2_heldout']:.4f}", f"{r['nrmse_heldout']:.4f}", r["n_params"]]
            for r in s["forms"]
        ],
    )
    text = "\n".join(reads) + "\n" + table(["quantity", "value"], rows) + "\n" + forms
    text += "".join(f"\nwarning: {w}" for w in run_.warnings)
    data = dict(s, lag=s["lag_s"], reads=reads)
    refused = not run_.verdict.ok and not args.force
    if refused:
        emit(args, text, data)
        return _refused(args, "; ".join(run_.verdict.reasons) + " (--force writes the map anyway)")
    run_.calibration.to_json(args.output)
    if args.plot:
        _plot(run_, args.plot)
    emit(
        args,
        text + f"\ncalibration: {args.output}" + (" (forced)" if s["verdict"] == "forced" else ""),
        data,
    )
    return 0


def _evaluate(args, cap, dis, reads) -> int:
    from selfsense.align import align, pair, refine_lag
    from selfsense.calibration import Calibration, check_unit, evaluate, rezero

    cal = Calibration.from_json(args.evaluate)
    if cal.input_unit != args.cap_unit:
        cal = check_unit(cal, args.cap_unit)
    al = align(
        cap,
        dis,
        max_lag=args.max_lag,
        window=_window(args.window),
        on_ambiguous="flag" if args.force else "raise",
    )
    if not args.no_refine and not al.ambiguous:
        al = refine_lag(cap, dis, al, order=4)
    pr = pair(cap, dis, al, apply_sign=True)
    before = evaluate(cal, pr.x, pr.y)
    warnings = list(al.warnings)
    if before["out_of_range"]:
        warnings.append(
            f"{before['out_of_range']} of {before['n']} inputs outside the map's fitted range"
        )
    rows = [
        ["lag (s)", f"{al.lag:+.3f} ({al.method}, confidence {al.confidence})"],
        ["points", str(before["n"])],
        ["R² (held-out: another recording)", f"{before['r2']:.4f}"],
        ["NRMSE", f"{before['nrmse']:.4f}"],
        ["mean error (m)", f"{before['offset']:+.3e}"],
    ]
    data: dict[str, Any] = {
        "lag_s": al.lag,
        "alignment_method": al.method,
        "alignment_confidence": al.confidence,
        "r2_heldout": before["r2"],
        "nrmse_heldout": before["nrmse"],
        "rmse_heldout": before["rmse"],
        "out_of_range": before["out_of_range"],
        "warnings": warnings,
        "reads": reads,
    }
    rz = None
    if args.rezero:
        rz = rezero(cal, pr.x, pr.y, gain=args.rezero == "gain")
        rows += [
            ["re-zero offset (m)", f"{rz.offset:+.3e}"],
            ["re-zero gain", f"{rz.gain:.4f}"],
            ["R² re-zeroed (held-out blocks)", f"{rz.after_heldout['r2']:.4f}"],
            ["NRMSE re-zeroed (held-out blocks)", f"{rz.after_heldout['nrmse']:.4f}"],
        ]
        data.update(
            rezero=args.rezero,
            offset=rz.offset,
            gain=rz.gain,
            r2_rezeroed=rz.after["r2"],
            r2_rezeroed_heldout=rz.after_heldout["r2"],
            nrmse_rezeroed_heldout=rz.after_heldout["nrmse"],
        )
        rz.calibration.to_json(args.output)
    if args.plot:
        _plot_evaluate(pr, cal, rz, args.plot)
    text = "\n".join(reads) + "\n" + table(["quantity", "value"], rows)
    text += "".join(f"\nwarning: {w}" for w in warnings)
    if rz is not None:
        text += f"\nre-zeroed calibration: {args.output}"
    emit(args, text, data)
    return 0


def _scatter_panel(b, y_mm, est_mm, label, color, marker="."):
    b.plot(y_mm, est_mm, marker, ms=2, alpha=0.4, color=color, label=label, rasterized=True)


def _identity(b, y_mm):
    lim = [float(np.nanmin(y_mm)), float(np.nanmax(y_mm))]
    b.plot(lim, lim, "k-", lw=1, label="identity (estimate = truth)")


def _plot(run_, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cal = run_.calibration
    est = cal.predict(run_.x)
    ho = run_.heldout
    y = run_.y
    s = run_.scores
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.4))
    a.plot(run_.t, y * 1e3, lw=1, color="k", label="truth (laser)")
    a.plot(run_.t, est * 1e3, lw=0.8, color="C0", label="estimate (fitted on all)")
    a.plot(run_.t, ho * 1e3, lw=0.8, color="C1", alpha=0.8, label="held-out prediction")
    a.set_xlabel("time (s, board clock)")
    a.set_ylabel("displacement (mm)")
    a.grid(alpha=0.3)
    a.legend(loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=3, fontsize=8, frameon=False)
    _scatter_panel(b, y * 1e3, est * 1e3, f"in-sample (R² {s['r2']:.4f})", "C0")
    _scatter_panel(b, y * 1e3, ho * 1e3, f"held-out (R² {s['r2_heldout']:.4f})", "C1")
    _identity(b, y * 1e3)
    b.set_xlabel("true (mm)")
    b.set_ylabel("estimated (mm)")
    b.set_title(f"{s['form_name']}, lag {s['lag_s']:+.3f} s", fontsize=10)
    b.grid(alpha=0.3)
    b.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False, markerscale=4)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _plot_evaluate(pr, cal, rz, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    y = pr.y * 1e3
    before = cal.predict(pr.x) * 1e3
    fig, (a, b) = plt.subplots(1, 2, figsize=(12, 4.4))
    a.plot(pr.t, y, lw=1, color="k", label="truth (laser)")
    a.plot(pr.t, before, lw=0.8, color="C3", label="saved map (before)")
    _scatter_panel(b, y, before, "before", "C3")
    if rz is not None:
        after = rz.calibration.predict(pr.x) * 1e3
        a.plot(pr.t, after, lw=0.8, color="C2", label="re-zeroed (after)")
        _scatter_panel(b, y, after, "after re-zero", "C2")
    _identity(b, y)
    a.set_xlabel("time (s, board clock)")
    a.set_ylabel("displacement (mm)")
    a.grid(alpha=0.3)
    a.legend(loc="upper left", bbox_to_anchor=(0.0, -0.16), ncol=3, fontsize=8, frameon=False)
    b.set_xlabel("true (mm)")
    b.set_ylabel("estimated (mm)")
    b.grid(alpha=0.3)
    b.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False, markerscale=4)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)
