"""Calibrate every real recording as the files are (the EMCO C80 loads and the authors'
other layouts), print the held-out tables of docs/calibration.md and draw
docs/figures/calibration_real.png (held-out predictions against the truth) and
docs/figures/calibration_rezero.png (a map of one load on another, before and after a
re-zero).

    python docs/scripts/calibrate_real_data.py [--data DIR] [--figures DIR]

DIR defaults to $SELFSENSE_DATA, else <repo>/../shared/data. Needs matplotlib.
The same numbers come from the command line, e.g.
``selfsense calibrate capacitance_0g.csv laser_0g.csv --json -``.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from selfsense.align import AlignmentError, align, pair, refine_lag
from selfsense.calibration import calibrate_recordings, rezero
from selfsense.io.tables import read_table

REPO = Path(__file__).resolve().parents[2]


def recordings(data: Path) -> list[tuple[str, Path, Path, dict]]:
    """(name, capacitance file, laser file, read options) of every pair found."""
    out = []
    emco = data / "emco-c80"
    for load in ("0g", "137g", "137add20g", "137add50g", "137add100g"):
        c, las = emco / f"capacitance_{load}.csv", emco / f"laser_{load}.csv"
        if c.exists() and las.exists():
            out.append((f"emco-c80 {load}", c, las, {}))
    lay = data / "authors-layouts"
    if (lay / "trek_dft_33g.csv").exists():
        out.append(("trek 33g", lay / "trek_dft_33g.csv", lay / "trek_laser_33g.csv", {}))
    if (lay / "trek_cap_test1.xlsx").exists():
        out.append(
            (
                "keyence + xlsx",
                lay / "trek_cap_test1.xlsx",
                lay / "keyence_laser_test1.csv",
                {"rate": 100.0},
            )
        )
    return out


def analyse(name: str, cp: Path, lp: Path, opts: dict) -> dict:
    cap, crep = read_table(cp, name="capacitance", unit="arbitrary")
    las, lrep = read_table(lp, scale=1e-3, name="displacement", unit="m", **opts)
    try:
        run = calibrate_recordings(cap, las, input_unit="arbitrary")
    except AlignmentError as e:
        return {"name": name, "refused": str(e), "reads": (crep, lrep)}
    return {"name": name, "run": run, "reads": (crep, lrep), "cap": cap, "las": las}


def table(rows: list[dict]) -> str:
    head = (
        "| recording | layouts read | lag (s) | alignment | form (why) | points (trimmed) | "
        "R² in-sample | R² held-out | NRMSE held-out | verdict |"
    )
    out = [head, "| " + " | ".join(["---"] * 10) + " |"]
    for r in rows:
        lay = " + ".join(rep.layout for rep in r["reads"])
        if "run" not in r:
            out.append(f"| {r['name']} | {lay} | – | refused: {r['refused']} | | | | | | refused |")
            continue
        s = r["run"].scores
        why = "lowest" if s["why"].startswith("lowest") else "1-SE rule"
        verdict = s["verdict"] + (f" ({'; '.join(s['reasons'])})" if s["reasons"] else "")
        out.append(
            f"| {r['name']} | {lay} | {s['lag_s']:+.3f} | {s['alignment_method']}, "
            f"{s['alignment_confidence']} | {s['form_name']} ({why}) | {s['points']} ({s['trimmed']}) | "
            f"{s['r2']:.4f} | {s['r2_heldout']:.4f} | {s['nrmse_heldout']:.4f} | {verdict} |"
        )
    return "\n".join(out)


def forms_table(rows: list[dict]) -> str:
    ok = [r for r in rows if "run" in r]
    forms = [t["form"] for t in ok[0]["run"].scores["forms"]]
    out = [
        "| recording | " + " | ".join(forms) + " |",
        "| " + " | ".join(["---"] * (len(forms) + 1)) + " |",
    ]
    for r in ok:
        s = r["run"].scores
        cells = [
            f"**{t['r2_heldout']:.4f}**"
            if t["form"] == s["form_name"]
            else f"{t['r2_heldout']:.4f}"
            for t in s["forms"]
        ]
        out.append(f"| {r['name']} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def figure(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if "run" in r]
    fig, axes = plt.subplots(
        len(ok),
        2,
        figsize=(13, 2.8 * len(ok)),
        gridspec_kw={"width_ratios": [1, 2.4]},
        squeeze=False,
    )
    for ax, r in zip(axes, ok, strict=True):
        run, s = r["run"], r["run"].scores
        y, ho = run.y * 1e3, run.heldout * 1e3
        est = run.calibration.predict(run.x) * 1e3
        a = ax[0]
        a.plot(y, ho, ".", ms=1.0, alpha=0.3, color="C1", rasterized=True, label="held-out")
        lims = [float(y.min()), float(y.max())]
        a.plot(lims, lims, "k-", lw=0.8, label="identity")
        a.set_xlabel("laser (mm)")
        a.set_ylabel("held-out estimate (mm)")
        a.set_title(f"{r['name']}: {s['form_name']}, held-out R² {s['r2_heldout']:.4f}", fontsize=9)
        a.legend(
            fontsize=7,
            loc="upper left",
            bbox_to_anchor=(0.0, -0.22),
            ncol=2,
            markerscale=6,
            frameon=False,
        )
        b = ax[1]
        b.plot(run.t, y, "k-", lw=0.8, label="laser (truth)")
        b.plot(run.t, est, "C0-", lw=0.6, label="estimate (fitted on all)")
        b.plot(run.t, ho, "C1-", lw=0.6, alpha=0.8, label="held-out prediction")
        b.set_xlabel("board time (s)")
        b.set_ylabel("displacement (mm)")
        b.set_title(
            f"lag {s['lag_s']:+.3f} s ({s['alignment_method']}, confidence {s['alignment_confidence']}), "
            f"verdict {s['verdict']}",
            fontsize=9,
        )
        b.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def transfer(rows: list[dict], src: str, dst: str, path: Path) -> str:
    """Apply the map of ``src`` to the recording ``dst``; re-zero one offset; figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = {r["name"]: r for r in rows if "run" in r}
    if src not in by or dst not in by:
        return ""
    cal = by[src]["run"].calibration
    cap, las = by[dst]["cap"], by[dst]["las"]
    p = pair(cap, las, refine_lag(cap, las, align(cap, las)), apply_sign=True)
    rz = rezero(cal, p.x, p.y)
    y = p.y * 1e3
    fig, ax = plt.subplots(1, 1, figsize=(7.5, 4))
    ax.plot(
        y,
        cal.predict(p.x) * 1e3,
        ".",
        ms=1,
        alpha=0.3,
        color="C3",
        label=f"before (R² {rz.before['r2']:.3f})",
        rasterized=True,
    )
    ax.plot(
        y,
        rz.calibration.predict(p.x) * 1e3,
        ".",
        ms=1,
        alpha=0.3,
        color="C2",
        label=f"re-zeroed (held-out R² {rz.after_heldout['r2']:.3f})",
        rasterized=True,
    )
    lims = [float(y.min()), float(y.max())]
    ax.plot(lims, lims, "k-", lw=0.8, label="identity")
    ax.set_xlabel(f"laser, {dst} (mm)")
    ax.set_ylabel(f"estimate by the {src} map (mm)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0), markerscale=8, frameon=False)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return (
        f"map of {src} on {dst}: R² {rz.before['r2']:.4f}, mean error {rz.before['offset'] * 1e3:+.3f} mm; "
        f"re-zeroed (offset {rz.offset * 1e3:+.3f} mm): R² {rz.after['r2']:.4f}, "
        f"held-out blocks {rz.after_heldout['r2']:.4f}"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    default = Path(os.environ.get("SELFSENSE_DATA", REPO.parent / "shared" / "data"))
    ap.add_argument("--data", type=Path, default=default)
    ap.add_argument("--figures", type=Path, default=REPO / "docs" / "figures")
    args = ap.parse_args(argv)
    found = recordings(args.data)
    if not found:
        print(f"no recordings at {args.data}", file=sys.stderr)
        return 2
    rows = [analyse(*f) for f in found]
    print(table(rows))
    print()
    print(forms_table(rows))
    print()
    for r in rows:
        print("; ".join(rep.describe() for rep in r["reads"]))
    figure(rows, args.figures / "calibration_real.png")
    line = transfer(
        rows, "emco-c80 137g", "emco-c80 137add20g", args.figures / "calibration_rezero.png"
    )
    if line:
        print()
        print(line)
    print(f"figures: {args.figures}/calibration_real.png, calibration_rezero.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
