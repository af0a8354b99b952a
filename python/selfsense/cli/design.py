"""Recommend the measuring resistor Rm for a transducer's capacitance range and supply,
check Ct and the ADC range, and print the Cramér-Rao noise bound on Ca over the range.

The set-up is ``--board`` (a preset or a board file; default the seed board): its supply,
sensing tone, Ct, Rs, both channels' chains and sample rate are the defaults; ``--supply``,
``--f``, ``--vnet``, ``--window-length`` and ``--chain`` override them."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from selfsense.board import default_window, describe
from selfsense.cli import _args
from selfsense.cli._args import add_board
from selfsense.cli._output import emit, table
from selfsense.errors import UnknownNameError

HELP = "component recommendation and noise bound for a transducer and supply"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ca-min",
        type=_args.positive,
        default=96e-12,
        help="smallest transducer capacitance, F (default 96 pF)",
    )
    p.add_argument(
        "--ca-max",
        type=_args.positive,
        default=1259e-12,
        help="largest transducer capacitance, F (default 1259 pF)",
    )
    add_board(p)
    p.add_argument(
        "--supply",
        default=None,
        help="a Supply preset ('authors_matlab', 'authors_firmware', 'firmware_v4_collect', "
        "'firmware_v4', 'firmware_v5', 'trek_50_12', 'emco_c80'); default the board's",
    )
    p.add_argument("--f", type=_args.positive, help="sensing frequency, Hz (default the board's)")
    p.add_argument("--vnet", type=_args.positive, help="sensing amplitude, V (default the board's)")
    p.add_argument(
        "--window-length",
        type=_args.count,
        help="samples per estimate (default ten sensing cycles: 400 on the seed board)",
    )
    p.add_argument(
        "--noise",
        type=_args.positive,
        default=1e-3,
        help="white noise per sample at the ADC pin, V rms (default 1e-3)",
    )
    p.add_argument(
        "--chain",
        default=None,
        help="both channels' chain: 'seed_board', 'upgrade_1mhz' or 'none' (default: the "
        "board's vnet and vm chains)",
    )


def run(args: argparse.Namespace) -> int:
    from selfsense.board import resolve
    from selfsense.chain import Chain
    from selfsense.circuit import Supply
    from selfsense.design import design

    if args.ca_min > args.ca_max:
        raise ValueError(f"--ca-min {args.ca_min:g} F is above --ca-max {args.ca_max:g} F")
    board = resolve(args.board)
    changes: dict[str, Any] = {}
    if args.supply:
        supply = getattr(Supply, args.supply, None)
        if supply is None or args.supply.startswith("_"):
            raise UnknownNameError(
                f"unknown supply preset {args.supply!r}", parameter="supply", value=args.supply
            )
        changes["supply"] = supply()
    if args.f is not None:
        changes["f"] = float(args.f)
    if args.vnet is not None:
        changes["amplitude"] = float(args.vnet)
    if args.chain not in (None, "none"):
        factory = getattr(Chain, args.chain, None)
        if factory is None or args.chain.startswith("_"):
            raise UnknownNameError(
                f"unknown chain preset {args.chain!r}", parameter="chain", value=args.chain
            )
        changes["vnet"] = changes["vm"] = factory()
    if changes:
        board = board.replace(**changes)
    if args.chain == "none":
        # no chain: noise at the network, no quantisation or ADC checks; the board's other
        # parts as they are
        parts: dict[str, Any] = dict(
            supply=board.supply,
            f=board.f,
            vnet=board.amplitude,
            ct=board.circuit.ct,
            rs=board.circuit.rs,
            fs=board.fs,
            window_length=args.window_length or default_window(board.fs, board.f),
        )
    else:
        parts = dict(board=board, window_length=args.window_length)
    d = design((args.ca_min, args.ca_max), noise_rms=args.noise, **parts)
    rows = [["recommended Rm", f"{d.rm / 1e3:.1f} kΩ"]]
    rows += [
        [f"std(Ca)/Ca at {c * 1e12:.0f} pF", f"{s * 100:.4f} %"]
        for c, s in zip(d.ca_grid, d.relative_std, strict=True)
    ]
    rows.append(
        ["transducer share of the measured current (min)", f"{d.transducer_current_fraction:.3f}"]
    )
    if d.pin_range is not None:
        rows.append(["Vm channel ADC-pin range", f"{d.pin_range[0]:.3f} - {d.pin_range[1]:.3f} V"])
    warnings = list(getattr(d, "warnings", []) or [])
    text = table(["quantity", "value"], rows) + "".join(f"\nwarning: {w}" for w in warnings)
    emit(
        args,
        text,
        {
            "rm": d.rm,
            "ca_grid": np.asarray(d.ca_grid).tolist(),
            "relative_std": np.asarray(d.relative_std).tolist(),
            "warnings": warnings,
            "update_rate_hz": d.update_rate,
            "board": describe(board),
        },
    )
    return 0
