"""Recommend the measuring resistor Rm for a transducer's capacitance range and supply,
check Ct and the ADC range, and print the Cramér-Rao noise bound on Ca over the range."""

from __future__ import annotations

import argparse

import numpy as np

from selfsense.cli._output import emit, table
from selfsense.errors import UnknownNameError

HELP = "component recommendation and noise bound for a transducer and supply"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--ca-min",
        type=float,
        default=96e-12,
        help="smallest transducer capacitance, F (default 96 pF)",
    )
    p.add_argument(
        "--ca-max",
        type=float,
        default=1259e-12,
        help="largest transducer capacitance, F (default 1259 pF)",
    )
    p.add_argument(
        "--supply",
        default="authors_firmware",
        help="'authors_firmware', 'trek_50_12' or 'emco_c80'",
    )
    p.add_argument("--f", type=float, default=1e3, help="sensing frequency, Hz (default 1e3)")
    p.add_argument("--vnet", type=float, default=12.0, help="sensing amplitude, V (default 12)")
    p.add_argument(
        "--window-length", type=int, default=400, help="samples per estimate (default 400)"
    )
    p.add_argument(
        "--noise",
        type=float,
        default=1e-3,
        help="white noise per sample at the ADC pin, V rms (default 1e-3)",
    )
    p.add_argument("--chain", default="seed_board", help="'seed_board', 'upgrade_1mhz' or 'none'")


def run(args: argparse.Namespace) -> int:
    from selfsense.chain import Chain
    from selfsense.circuit import Supply
    from selfsense.design import design

    supply = getattr(Supply, args.supply, None)
    if supply is None:
        raise UnknownNameError(
            f"unknown supply preset {args.supply!r}", parameter="supply", value=args.supply
        )
    chain = None if args.chain == "none" else getattr(Chain, args.chain)()
    d = design(
        (args.ca_min, args.ca_max),
        supply(),
        f=args.f,
        vnet=args.vnet,
        window_length=args.window_length,
        noise_rms=args.noise,
        chain=chain,
    )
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
        },
    )
    return 0
