"""Estimate the transducer's capacitance (and Rs, the calibrated displacement) from a
recording of the board's two ADC channels, or live from a board on a serial port.

The input recording (``selfsense.io`` format, .npz or .csv) holds either a column
``codes`` shaped (n, 2) (Vnet, Vm ADC codes) or two columns ``vnet`` and ``vm`` (volts),
and metadata: the set-up as ``board`` (the dict of :meth:`selfsense.Board.to_dict`, as
``selfsense simulate`` writes it), or, in older recordings, ``fs``, ``f``, ``circuit``,
``supply``, ``chain_vnet`` and ``chain_vm``. ``--board`` (a preset name or a board file)
replaces the stored set-up; ``--fs``, ``--f``, ``--circuit`` and ``--supply`` change its
parts. Live from a board (``--serial``) the set-up is ``--board`` (default: the seed
board), so the codes are de-embedded through the same chains as a file of that board. The output recording has one row per window: ``t``
(s, window centre), ``ca`` (F), ``rs`` (ohm), ``x`` (calibrated variable, when a
calibration is given) and ``status`` (solver status code)."""

from __future__ import annotations

import argparse
import math
import sys
import time
from typing import Any

import numpy as np

from selfsense.board import as_json, default_window, describe
from selfsense.cli._output import emit, table

HELP = "recording (or serial board) of ADC codes -> capacitance recording"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", nargs="?", help="input recording (.npz or .csv); omit with --serial")
    p.add_argument("-o", "--output", help="output recording (.npz or .csv)")
    p.add_argument(
        "--serial", metavar="PORT", help="read frames live from a board on this serial port"
    )
    p.add_argument(
        "--baud", type=int, default=2_000_000, help="serial line rate, bit/s (default 2e6)"
    )
    p.add_argument(
        "--max-seconds", type=float, default=math.inf, help="stop a live run after this long, s"
    )
    p.add_argument("--fs", type=float, help="sample rate, Hz (default: the recording's meta)")
    p.add_argument("--f", type=float, help="sensing frequency, Hz (default: the recording's meta)")
    p.add_argument("--window-length", type=int, help="window, samples (default: 10 sensing cycles)")
    p.add_argument("--hop", type=int, help="samples between estimates (default: the window)")
    p.add_argument("--window", default="hann", help="window function (default hann)")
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
    fs = args.fs or (None if args.board else meta.get("fs"))
    f = args.f or (None if args.board else meta.get("f"))
    if fs:
        changes["fs"] = float(fs)
    if f:
        changes["f"] = float(f)
    if args.circuit:
        changes["circuit"] = _parse_obj(args.circuit, Circuit)
    if args.supply:
        changes["supply"] = _parse_obj(args.supply, Supply)
    return b.replace(**changes) if changes else b


def _pipeline(args, board, volts: bool = False):
    from selfsense.pipeline import build_pipeline

    fs, f = board.fs, board.f
    n = args.window_length or default_window(fs, f)
    cal = None
    if args.calibration:
        from selfsense.calibration import Calibration

        with open(args.calibration) as fh:
            cal = Calibration.from_json(fh.read())
        # the pipeline's Ca is in F: convert a pF map, refuse an arbitrary-unit one
        from selfsense.calibration import check_unit

        cal = check_unit(cal, "F")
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
    return pipe, fs, n, (args.hop or n), cal is not None


def _columns(block: dict, order: list[int] | None = None) -> np.ndarray:
    if "codes" in block:
        codes = block["codes"]
        # a board whose raw stream is (Vm, Vnet): put it into the library's (Vnet, Vm)
        return codes if order in (None, [0, 1]) else np.ascontiguousarray(codes[:, order])
    if "vnet" in block and "vm" in block:
        return np.stack([block["vnet"], block["vm"]], axis=1)
    raise KeyError("the recording needs a 'codes' column (n, 2) or 'vnet' and 'vm' columns")


def run(args: argparse.Namespace) -> int:
    from selfsense.io import RecordingWriter, iter_chunks, load
    from selfsense.pipeline import records

    if (args.input is None) == (args.serial is None):
        raise ValueError("give an input recording or --serial PORT (one of them)")
    if args.serial:
        return _live(args)
    from pathlib import Path

    path = Path(args.input)
    head = load(path) if path.suffix.lower() == ".csv" else None
    meta = head.meta if head else _npz_meta(path)
    first = head.columns if head else next(iter(iter_chunks(path)), {})
    board = resolve_board(args, meta)
    pipe, fs, n, hop, calibrated = _pipeline(args, board, volts="codes" not in first)
    order = list(board.columns)
    from rich.progress import track

    blocks = [head.columns] if head else iter_chunks(path)
    total = 1 if head else int(_npz_chunks(path))
    out: dict[str, list[np.ndarray]] = {"t": [], "ca": [], "rs": [], "x": [], "status": []}
    k = 0
    for block in track(
        blocks,
        total=total,
        description="estimating",
        disable=args.quiet or total < 4,
        transient=True,
    ):
        r = records(pipe.process(_columns(block, order)))
        m = len(r["ca"])
        out["t"].append(((k + np.arange(m)) * hop + (n - 1) / 2) / fs)
        k += m
        for c in ("ca", "rs", "x"):
            out[c].append(r[c])
        out["status"].append(r["solve_status"])
    cols = {c: np.concatenate(v) if v else np.zeros(0) for c, v in out.items()}
    if not calibrated:
        cols.pop("x")
    units = {"t": "s", "ca": "F", "rs": "ohm", "x": "m", "status": "code", "x_out_of_range": ""}
    # calibration: windows whose Ca lies outside the fitted range (selfsense.calibration)
    if calibrated:
        from selfsense.calibration import Calibration, apply_to_estimates

        out_warn = apply_to_estimates(Calibration.from_json(args.calibration), cols)
        if out_warn:
            print(f"warning: {out_warn}", file=sys.stderr)
    ok = cols["status"] == 0
    if args.output:
        spec = {c: (v.dtype, v.shape[1:], units[c]) for c, v in cols.items()}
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
    if args.plot:
        _plot(cols, args.plot)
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


def _plot(cols: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = 2 if "x" in cols else 1
    fig, axes = plt.subplots(rows, 1, figsize=(8, 2.6 * rows), sharex=True, squeeze=False)
    axes[0, 0].plot(cols["t"], cols["ca"] * 1e12, lw=1)
    axes[0, 0].set_ylabel("Ca (pF)")
    if rows == 2:
        axes[1, 0].plot(cols["t"], cols["x"] * 1e3, lw=1)
        axes[1, 0].set_ylabel("x (mm)")
    axes[-1, 0].set_xlabel("time (s)")
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _npz_chunks(path) -> int:
    import json
    import zipfile

    with zipfile.ZipFile(path) as z:
        return json.loads(z.read("meta.json"))["chunks"]


def _npz_meta(path) -> dict:
    import json
    import zipfile

    from selfsense.io import RecordingError

    try:
        with zipfile.ZipFile(path) as z:
            return json.loads(z.read("meta.json"))["meta"]
    except KeyError:
        raise RecordingError(
            f"{path}: truncated recording: no meta.json (was the writer closed?)"
        ) from None


def _live(args) -> int:
    from selfsense.io.board import FrameReader, open_port
    from selfsense.pipeline import records

    meta: dict = {}
    board = resolve_board(args, meta)
    pipe, fs, n, hop, _ = _pipeline(args, board)
    order = list(board.columns)  # the board's (Vnet, Vm) columns
    port = open_port(args.serial, args.baud)
    reader = FrameReader()
    t0 = time.monotonic()
    windows = 0
    gaps_seen = 0
    try:
        while time.monotonic() - t0 < args.max_seconds:
            chunk = port.read(4096)
            if not chunk:
                break
            for frame in reader.feed(chunk):
                if len(reader.stats.gaps) > gaps_seen:
                    gaps_seen = len(reader.stats.gaps)
                    pipe.reset()  # the phase reference is tied to the sample index
                    print(
                        f"gap: {reader.stats.gaps[-1].samples} samples lost, detector restarted",
                        file=sys.stderr,
                    )
                data = frame.data if order == [0, 1] else frame.data[:, order]
                r = records(pipe.process(np.ascontiguousarray(data)))
                for ca, st in zip(r["ca"], r["solve_status"], strict=True):
                    windows += 1
                    if not args.quiet:
                        print(f"{windows}\t{ca:.17g}\t{int(st)}", flush=True)
    finally:
        port.close()
    emit(
        args,
        "",
        {
            "windows": windows,
            "frames": reader.stats.frames,
            "crc_errors": reader.stats.crc_errors,
            "frames_lost": reader.stats.frames_lost,
            "board": describe(board),
        },
    )
    return 0 if windows else 1
