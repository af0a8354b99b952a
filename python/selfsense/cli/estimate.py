"""Estimate the transducer's capacitance (and Rs, the calibrated displacement) from a
recording of the board's two ADC channels, or live from a board on a serial port.

The input recording (``selfsense.io`` format, .npz or .csv) holds either a column
``codes`` shaped (n, 2) (Vnet, Vm ADC codes) or two columns ``vnet`` and ``vm`` (volts),
and metadata: the set-up as ``board`` (the dict of :meth:`selfsense.Board.to_dict`, as
``selfsense simulate`` writes it), or, in older recordings, ``fs``, ``f``, ``circuit``,
``supply``, ``chain_vnet`` and ``chain_vm``. ``--board`` (a preset name or a board file)
replaces the stored set-up; ``--fs``, ``--f``, ``--circuit`` and ``--supply`` change its
parts. Live from a board (``--serial``) the set-up is ``--board`` (default: the seed
board), so the codes are de-embedded through the same chains as a file of that board, and
the authors' firmware's line text is read as well as our binary frames (``--format``,
detected by default; see :mod:`selfsense.cli.live`); a live run ends when the board stops
sending, after ``--max-seconds`` or on Ctrl-C, and prints its summary (and writes ``-o``)
in every case; frames with another channel count than the board's are skipped and
counted. The output recording has one row per window: ``t``
(s, window centre), ``ca`` (F), ``rs`` (ohm), ``x`` (calibrated variable, when a
calibration is given) and ``status`` (solver status code)."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

import numpy as np

from selfsense.board import as_json, default_window, describe
from selfsense.cli import _args
from selfsense.cli._args import check_number
from selfsense.cli._output import FIGURE_SUFFIXES, check_output, emit, save_figure, table

HELP = "recording (or serial board) of ADC codes -> capacitance recording"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", nargs="?", help="input recording (.npz or .csv); omit with --serial")
    p.add_argument("-o", "--output", help="output recording (.npz or .csv)")
    p.add_argument(
        "--serial", metavar="PORT", help="read frames live from a board on this serial port"
    )
    p.add_argument(
        "--baud",
        type=_args.count,
        default=None,
        help="serial line rate, bit/s (default 115200 for the firmware's text, 2e6 for "
        "frames; a Teensy's USB serial ignores it)",
    )
    p.add_argument(
        "--max-seconds",
        type=_args.positive_or_inf,
        default=math.inf,
        help="stop a live run after this long, s (default: until the board stops or Ctrl-C)",
    )
    p.add_argument(
        "--fs", type=_args.positive, help="sample rate, Hz (default: the recording's meta)"
    )
    p.add_argument(
        "--f", type=_args.positive, help="sensing frequency, Hz (default: the recording's meta)"
    )
    p.add_argument(
        "--window-length", type=_args.count, help="window, samples (default: 10 sensing cycles)"
    )
    p.add_argument(
        "--hop", type=_args.count, help="samples between estimates (default: the window)"
    )
    p.add_argument(
        "--window",
        default=None,
        help="window function (default hann, as the API: selfsense.board.DEFAULT_WINDOW says why)",
    )
    p.add_argument(
        "--method",
        default="phasor",
        choices=["phasor", "a1_exact", "a1", "a1_printed"],
        help="solver",
    )
    p.add_argument(
        "--board",
        default=None,
        metavar="NAME|FILE",
        help="the set-up: a preset (seed, upgrade, firmware_v4_collect, firmware_v4, "
        "firmware_v5) or a board file (.toml/.json); default: the recording's, else seed",
    )
    p.add_argument(
        "--circuit",
        default=None,
        help="change the board's circuit: 'authors_board' or rm=...,ct=...,rs=...[,rp=...] (SI)",
    )
    p.add_argument(
        "--supply",
        default=None,
        help="change the board's supply: 'authors_matlab', 'firmware_v4_collect', "
        "'firmware_v4', 'firmware_v5', 'trek_50_12', 'emco_c80' or rps=...,rpp=...,cf=...",
    )
    p.add_argument(
        "--calibration",
        metavar="JSON",
        help="calibration (selfsense.calibration JSON) to map Ca to displacement",
    )
    p.add_argument("--plot", help="write a figure of Ca (and x) against time to this PNG")
    from selfsense.cli import live

    live.add_arguments(p)


def _parse_obj(spec: str, cls: Any) -> Any:
    from selfsense.errors import ParameterError, UnknownNameError

    name = cls.__name__.lower()
    if "=" not in spec:
        factory = getattr(cls, spec, None)
        if factory is None or spec.startswith("_"):
            raise UnknownNameError(f"unknown {name} preset {spec!r}", parameter=name, value=spec)
        return factory()
    kv = {}
    for part in spec.split(","):
        k, _, v = part.partition("=")
        try:
            kv[k.strip()] = float(v)
        except ValueError:
            raise ParameterError(
                f"--{name}: {k.strip()}={v!r} is not a number", parameter=k.strip(), value=v
            ) from None
    return cls(**kv)


def _stored_board(meta: dict) -> Any:
    """The set-up a recording's metadata describes (None when it has none)."""
    from selfsense.board import Board

    if "board" in meta:
        return Board.from_dict(meta["board"])
    legacy = {k: meta[k] for k in ("circuit", "supply") if meta.get(k)}
    for key, field in (("chain_vnet", "vnet"), ("chain_vm", "vm")):
        if meta.get(key):
            legacy[field] = meta[key]
    if not legacy and not (meta.get("fs") and meta.get("f")):
        return None
    b = Board.seed()
    return b.replace(**legacy) if legacy else b


def resolve_board(args: argparse.Namespace, meta: dict) -> Any:
    """The board for this run: ``--board``, else the recording's, else the seed board;
    then ``--fs``, ``--f``, ``--circuit`` and ``--supply`` change its parts."""
    from selfsense import Circuit, Supply
    from selfsense.board import Board, resolve

    stored = _stored_board(meta)
    b = resolve(args.board) if args.board else (stored or Board.seed())
    changes: dict[str, Any] = {}
    # only "not given" takes the default: a given value is used (and was checked) as is
    fs = args.fs if args.fs is not None else (None if args.board else meta.get("fs"))
    f = args.f if args.f is not None else (None if args.board else meta.get("f"))
    if fs is not None:
        name = "--fs" if args.fs is not None else "the recording's meta 'fs'"
        changes["fs"] = float(check_number(fs, name, minimum=0.0))
    if f is not None:
        name = "--f" if args.f is not None else "the recording's meta 'f'"
        changes["f"] = float(check_number(f, name, minimum=0.0))
    if args.circuit:
        changes["circuit"] = _parse_obj(args.circuit, Circuit)
    if args.supply:
        changes["supply"] = _parse_obj(args.supply, Supply)
    return b.replace(**changes) if changes else b


def load_calibration(path: str | None, ca_unit: str) -> Any:
    """The ``--calibration`` map for a capacitance in ``ca_unit`` (converted from the map's
    own unit, or refused naming both); ``None`` without one."""
    if not path:
        return None
    from selfsense.calibration import Calibration, check_unit

    with open(path, encoding="utf-8") as fh:
        text = fh.read()
    try:
        return check_unit(Calibration.from_json(text), ca_unit)
    except (ValueError, KeyError, TypeError) as e:
        raise type(e)(f"--calibration {path}: {e}") from None


def _pipeline(args, board, volts: bool = False):
    from selfsense.pipeline import build_pipeline

    fs, f = board.fs, board.f
    if args.window_length is not None:
        n = args.window_length
    else:
        cycles = 10.0 * fs / f  # the default: ten sensing cycles
        if cycles > 2**40:
            raise ValueError(
                f"fs = {fs:g} Hz over f = {f:g} Hz gives a ten-cycle window of {cycles:.3g} "
                "samples: check --fs and --f, or give --window-length"
            )
        n = default_window(fs, f)
    cal = load_calibration(args.calibration, "F")  # the pipeline's Ca is in F
    # volts at the network (columns vnet, vm) are not de-embedded; ADC codes are, through
    # the board's chains
    setup: dict[str, Any] = (
        {"f": f, "fs": fs, "circuit": board.circuit, "supply": board.supply}
        if volts
        else {"board": board}
    )
    pipe = build_pipeline(
        window_length=n,
        hop=args.hop,
        method=args.method,
        calibration=cal,
        window=args.window,
        **setup,
    )
    return pipe, fs, n, (args.hop if args.hop is not None else n), cal is not None


def _columns(block: dict, order: list[int] | None = None) -> np.ndarray:
    if "codes" in block:
        codes = block["codes"]
        # a board whose raw stream is (Vm, Vnet): put it into the library's (Vnet, Vm)
        return codes if order in (None, [0, 1]) else np.ascontiguousarray(codes[:, order])
    if "vnet" in block and "vm" in block:
        return np.stack([block["vnet"], block["vm"]], axis=1)
    raise KeyError("the recording needs a 'codes' column (n, 2) or 'vnet' and 'vm' columns")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from selfsense.demod import window_times
    from selfsense.io import RecordingWriter, load
    from selfsense.io.recording import _kind, _unsupported
    from selfsense.pipeline import records

    if (args.input is None) == (args.serial is None):
        raise ValueError("give an input recording or --serial PORT (one of them)")
    check_output(args.output, "-o", (".npz", ".csv"))
    check_output(args.plot, "--plot", FIGURE_SUFFIXES)
    if args.serial:
        return _live(args)

    path = Path(args.input)
    if _kind(path) not in (".npz", ".csv"):
        raise _unsupported(path)
    head = load(path) if _kind(path) == ".csv" else None
    meta, total = (head.meta, 1) if head else _npz_head(path)
    if head:
        first = head.columns
    else:
        gen = _blocks(path)
        first = next(gen, {})
        gen.close()
    board = resolve_board(args, meta)
    pipe, fs, n, hop, calibrated = _pipeline(args, board, volts="codes" not in first)
    order = list(board.columns)
    from rich.console import Console
    from rich.progress import track

    blocks = [head.columns] if head else _blocks(path)
    out: dict[str, list[np.ndarray]] = {"t": [], "ca": [], "rs": [], "x": [], "status": []}
    k = 0
    for block in track(
        blocks,
        total=total,
        description="estimating",
        disable=args.quiet or total < 4 or not sys.stderr.isatty(),
        transient=True,
        console=Console(stderr=True),
    ):
        r = records(pipe.process(_columns(block, order)))
        m = len(r["ca"])
        out["t"].append(window_times(m, fs, n, hop, start=k))
        k += m
        for c in ("ca", "rs", "x"):
            out[c].append(r[c])
        out["status"].append(r["solve_status"])
    cols = {c: np.concatenate(v) if v else np.zeros(0) for c, v in out.items()}
    if not calibrated:
        cols.pop("x")
    # calibration: windows whose Ca lies outside the fitted range (selfsense.calibration)
    if calibrated:
        from selfsense.calibration import Calibration, apply_to_estimates

        with open(args.calibration, encoding="utf-8") as fh:
            out_warn = apply_to_estimates(Calibration.from_json(fh.read()), cols)
        if out_warn:
            print(f"warning: {out_warn}", file=sys.stderr)
    ok = cols["status"] == 0
    if args.plot:  # before -o: a figure that fails leaves -o as it was
        _plot(cols, args.plot)
    if args.output:
        spec = {c: (v.dtype, v.shape[1:], _UNITS[c]) for c, v in cols.items()}
        with RecordingWriter(
            args.output,
            spec,
            meta={
                "source": str(path),
                "fs": fs,
                "window_length": n,
                "hop": hop,
                "board": as_json(board),
            },
        ) as w:
            w.write(cols)
    ca = cols["ca"][ok]
    summary = {
        "windows": int(len(ok)),
        "solved": int(ok.sum()),
        "ca_mean_pF": float(ca.mean() * 1e12) if len(ca) else math.nan,
        "ca_std_pF": float(ca.std() * 1e12) if len(ca) else math.nan,
        "board": describe(board),
    }
    if "x_out_of_range" in cols:
        summary["x_out_of_range"] = int(np.count_nonzero(cols["x_out_of_range"]))
    emit(
        args,
        table(
            ["windows", "solved", "mean Ca (pF)", "std Ca (pF)"],
            [
                [
                    summary["windows"],
                    summary["solved"],
                    f"{summary['ca_mean_pF']:.3f}",
                    f"{summary['ca_std_pF']:.4f}",
                ]
            ],
        ),
        summary,
    )
    return 0 if ok.any() else 1


#: Units of the output columns.
_UNITS = {"t": "s", "ca": "F", "rs": "ohm", "x": "m", "status": "code", "x_out_of_range": ""}


def _plot(cols: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [c for c in ("ca", "x") if c in cols]
    fig, axes = plt.subplots(
        len(panels), 1, figsize=(8, 2.6 * len(panels)), sharex=True, squeeze=False
    )
    for a, c in zip(axes[:, 0], panels, strict=True):
        scale, label = (1e12, "Ca (pF)") if c == "ca" else (1e3, "x (mm)")
        a.plot(cols["t"], cols[c] * scale, lw=1)
        a.set_ylabel(label)
    axes[-1, 0].set_xlabel("time (s)")
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    plt.close(fig)


def _npz_head(path) -> tuple[dict, int]:
    """A recording's metadata and chunk count, checked (the rows are read later)."""
    from pathlib import Path

    from selfsense.io.recording import _npz_meta, _open_zip

    with _open_zip(Path(path)) as z:
        m = _npz_meta(z, Path(path))
    return dict(m["meta"]), int(m["chunks"])


def _blocks(path):
    from selfsense.io import iter_chunks

    return iter_chunks(path)


def _live(args) -> int:
    """Estimate live from a board (:mod:`selfsense.cli.live`)."""
    from selfsense.cli import live

    board = resolve_board(args, {})

    def make_pipeline(b):
        return _pipeline(args, b)

    return live.run_live(args, board, make_pipeline)
