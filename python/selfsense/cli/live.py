"""``selfsense estimate --serial``: live from a board, in the board's own format.

Two kinds of stream are read: our binary frames (:mod:`selfsense.io.board`) of ADC codes
(solved here through the board's chains and the pipeline) or of the board's own
per-window estimates (float32 frames: Ca, and the command if the board sends it, as a board
running the pipeline itself does, e.g. ``firmware/``), and the authors' firmware's line
text (:mod:`selfsense.io.text`: a capacitance per line, a displacement per line, or the
``theta |V_Rm| |V_Tot|`` phasor columns, solved by the exact phasor solve on ``--board``).
``--format auto`` (the default) looks at the first bytes and says what it chose.

What a run gives: a header and one time-stamped line per estimate on standard output
(standard error with ``--json -``, whose standard output is the JSON alone), ``-o``
streamed as the estimates come (a run killed without its end leaves a ``.partial`` whose
truncation ``load`` detects), ``--plot`` at the end, and a summary however the run ends
(the board stops, ``--max-seconds``, Ctrl-C). A board that sends nothing within ``--wait``
seconds ends the run with a message saying how long it waited.
"""

from __future__ import annotations

import math
import sys
import time
from typing import Any

import numpy as np

from selfsense.io.board import FLOAT32_KIND

#: Formats of ``--format``.
FORMATS = ("auto", "frames", "capacitance", "displacement", "phasor")

#: Units of the output columns (``ca`` may instead be "arbitrary": the board's numbers).
UNITS = {"t": "s", "ca": "F", "rs": "ohm", "x": "m", "command": "V", "status": "code"}

_FLUSH_S = 0.5  # -o is written at least this often (and at the end)


def add_arguments(p: Any) -> None:
    """The live-mode flags of ``estimate``."""
    from selfsense.cli import _args
    from selfsense.io.text import UNITS as TEXT_UNITS

    p.add_argument(
        "--format",
        default="auto",
        choices=FORMATS,
        help="what the board sends: our binary frames, or the authors' firmware text "
        "(a capacitance, a displacement or 'theta |V_Rm| |V_Tot|' per line); "
        "default auto (detected from the first bytes and printed)",
    )
    units = sorted({u for v in TEXT_UNITS.values() for u in v})
    p.add_argument(
        "--unit",
        choices=units,
        help="unit of a one-value text stream (default: pF for capacitance, mm for "
        "displacement; 'arbitrary' keeps the board's numbers, e.g. DFT counts)",
    )
    p.add_argument(
        "--wait",
        type=_args.positive,
        default=5.0,
        help="how long a live run waits for the board's first bytes, s (default 5)",
    )


def run_live(args: Any, board: Any, make_pipeline: Any) -> int:
    """Run a live estimate; returns the exit code (0 if anything was estimated)."""
    from selfsense.board import as_json, describe
    from selfsense.cli._output import emit
    from selfsense.io.board import open_port
    from selfsense.io.text import LAYOUTS, LineReader, sniff

    rows_out = sys.stderr if getattr(args, "json", None) == "-" else sys.stdout
    baud = args.baud or (115_200 if args.format in LAYOUTS else 2_000_000)
    try:
        port = open_port(args.serial, baud)
    except (OSError, ImportError, ValueError) as e:  # SerialException is an OSError
        raise type(e)(f"--serial {args.serial}: {e}") from None
    t_start = time.time()
    t0 = time.monotonic()
    summary: dict[str, Any] = {"board": describe(board), "port": args.serial}
    writer = None
    closed: list[str] = []  # why the other end went away (a board unplugged, a socket closed)

    def read() -> bytes:
        if closed:
            return b""
        try:
            return port.read(4096)
        except OSError as e:  # pyserial's SerialException
            closed.append(f"disconnected ({e})")
            return b""

    try:
        # --- the first bytes: a silent board is said as such, with the time waited
        first = b""
        limit = min(args.wait, args.max_seconds)
        while not first and not closed and time.monotonic() - t0 < limit:
            first = read()
        if not first:
            waited = time.monotonic() - t0
            msg = (
                f"no bytes from {args.serial} in {waited:.1f} s (--wait {args.wait:g}): is the "
                "board's sketch running and sending, and is this its port?"
            )
            print(f"selfsense estimate: {msg}", file=sys.stderr)
            emit(args, "", {**summary, "windows": 0, "error": msg, "waited_s": waited})
            return 1
        fmt = args.format
        why = "given"
        if fmt == "auto":
            # more bytes until the kind is clear (at most 64 kB or 1 s)
            kind = sniff(first)
            while kind == "unknown" and len(first) < 65536 and time.monotonic() - t0 < limit + 1:
                more = read()
                if not more:
                    break
                first += more
                kind = sniff(first)
            fmt, why = ("frames", "binary sync words") if kind != "text" else ("text", "")
        if fmt == "frames":
            src: Any = _Frames(board, make_pipeline)
        else:
            from selfsense.cli.estimate import load_calibration

            reader = LineReader("auto" if fmt == "text" else fmt)
            # the map's input unit must be the stream's (F, or the board's own numbers)
            cal_unit = "arbitrary" if args.unit == "arbitrary" else "F"
            src = _Text(reader, args.unit, board, load_calibration(args.calibration, cal_unit))
        # a text stream's layout (so its columns) is known on its first line of numbers
        early = [src.feed(first, time.time() - t_start)]
        while not src.decided and time.monotonic() - t0 < limit + 1:
            more = read()
            if not more:
                break
            early.append(src.feed(more, time.time() - t_start))
        names = src.columns()
        units = {**UNITS, **src.units()}
        if args.output:
            from selfsense.io import RecordingWriter

            spec = {c: ("int64" if c == "status" else "float64", (), units[c]) for c in names}
            writer = RecordingWriter(
                args.output,
                spec,
                meta={
                    "source": f"serial {args.serial}",
                    "format": src.layout,
                    "t0_unix": t_start,
                    "board": as_json(board),
                    **src.meta(),
                },
            )
        cols: dict[str, list[np.ndarray]] = {c: [] for c in names}
        pending: dict[str, list[np.ndarray]] = {c: [] for c in names}
        last_flush = time.monotonic()
        stopped = None
        if not args.quiet:
            print(f"# format: {src.describe(why)}", file=sys.stderr)
            print("# " + "\t".join(f"{c}_{units[c]}" for c in names), file=rows_out)

        def take(block: dict[str, np.ndarray] | None) -> None:
            if not block:
                return
            for c in names:
                cols[c].append(block[c])
                pending[c].append(block[c])
            if not args.quiet:
                _print_rows(block, names, rows_out)

        for b in early:
            take(b)
        try:
            while True:
                if writer is not None and (time.monotonic() - last_flush > _FLUSH_S):
                    _flush(writer, pending)
                    last_flush = time.monotonic()
                if time.monotonic() - t0 >= args.max_seconds:
                    stopped = "max-seconds"
                    break
                chunk = read()
                if not chunk:
                    break
                take(src.feed(chunk, time.time() - t_start))
            take(src.finish(time.time() - t_start))
            if closed:
                stopped = closed[0]
        except KeyboardInterrupt:
            stopped = "interrupted"  # Ctrl-C is how a live run is ended: summary as usual
        if writer is not None:
            _flush(writer, pending)
    except BaseException:
        if writer is not None:
            writer.abort("error")
        raise
    finally:
        port.close()
    out = {c: np.concatenate(v) if v else np.zeros(0) for c, v in cols.items()}
    n = len(out["t"])
    if args.plot and n:
        from selfsense.cli.estimate import _plot

        _plot(out, args.plot)
    if writer is not None:
        writer.close()
    summary.update({"format": src.layout, "windows": n, **src.stats()})
    if stopped:
        summary["stopped"] = stopped
    text = (
        f"live ({src.layout}): {n} estimates; "
        + src.stats_text()
        + (f"; {stopped}" if stopped else "")
    )
    if not args.quiet:
        print(text, file=sys.stderr)
    emit(args, "", summary)
    return 0 if n else 1


def _print_rows(block: dict, names: list[str], out: Any) -> None:
    rows = np.column_stack([np.asarray(block[c], dtype=np.float64) for c in names])
    lines = []
    for r in rows:
        lines.append(
            "\t".join(
                str(int(v)) if c == "status" and math.isfinite(v) else repr(float(v))
                for c, v in zip(names, r, strict=True)
            )
        )
    print("\n".join(lines), file=out, flush=True)


def _flush(writer: Any, pending: dict[str, list[np.ndarray]]) -> None:
    if not any(pending.values()):
        return
    block = {c: np.concatenate(v) for c, v in pending.items()}
    writer.write(block)
    for v in pending.values():
        v.clear()


class _Frames:
    """Our binary frames: ADC codes through the board's pipeline, or the board's own
    estimates (float32 frames: channel 0 Ca in F, channel 1 the command in V)."""

    layout = "frames"

    def __init__(self, board: Any, make_pipeline: Any) -> None:
        from selfsense.io.board import FrameReader

        self.pipe, self.fs, self.n, self.hop, self.calibrated = make_pipeline(board)
        self.order = list(board.columns)
        self.channels = max(self.order) + 1
        self.reader = FrameReader()
        # what the frames carry, from the first one: None (none yet), False ADC codes,
        # True the board's own estimates (float32 values)
        self.values: bool | None = None
        self.value_channels = 0
        self.windows = 0
        self.skipped = 0
        self.gaps_seen = 0
        self.restarts_seen = 0
        self.duplicates_seen = 0

    @property
    def decided(self) -> bool:
        return self.values is not None

    def describe(self, why: str) -> str:
        what = "the board's own estimates" if self.values else "ADC codes"
        return f"binary frames of {what} ({why})"

    def columns(self) -> list[str]:
        if self.values:
            return ["t", "ca", *(["command"] if self.value_channels > 1 else []), "status"]
        return ["t", "ca", "rs", *(["x"] if self.calibrated else []), "status"]

    def units(self) -> dict[str, str]:
        return {}

    def meta(self) -> dict[str, Any]:
        return {"fs": self.fs, "window_length": self.n, "hop": self.hop}

    def feed(self, chunk: bytes, t_host: float) -> dict[str, np.ndarray] | None:
        from selfsense.demod import window_times
        from selfsense.pipeline import records

        parts = []
        for frame in self.reader.feed(chunk):
            st = self.reader.stats
            if len(st.gaps) > self.gaps_seen:
                self.gaps_seen = len(st.gaps)
                self.pipe.reset()  # the phase reference is tied to the sample index
                g = st.gaps[-1]
                print(
                    f"gap: {g.frames} frames ({g.samples} samples) lost after frame "
                    f"{g.after_seq}, detector restarted",
                    file=sys.stderr,
                )
            if len(st.restarts) > self.restarts_seen:
                self.restarts_seen = len(st.restarts)
                self.pipe.reset()
                rst = st.restarts[-1]
                print(
                    f"sequence restarted: frame {rst.seq} after {rst.after_seq} (a board reset or "
                    "a rewound stream; nothing counted as lost), detector restarted",
                    file=sys.stderr,
                )
            if st.duplicates > self.duplicates_seen:
                self.duplicates_seen = st.duplicates
                print(
                    f"a frame received twice: the copy dropped ({st.duplicates} so far)",
                    file=sys.stderr,
                )
            values = frame.kind == FLOAT32_KIND
            if self.values is None:
                self.values = values
                self.value_channels = frame.data.shape[1]
            if values != self.values or (values and frame.data.shape[1] != self.value_channels):
                self.skipped += 1
                print(
                    f"frame {frame.seq}: {'values' if values else 'codes'} of "
                    f"{frame.data.shape[1]} channels after frames of "
                    f"{'values' if self.values else 'codes'}: skipped",
                    file=sys.stderr,
                )
                continue
            if values:
                parts.append(self._estimates(frame.data))
                continue
            if frame.data.ndim != 2 or frame.data.shape[1] != self.channels:
                self.skipped += 1
                print(
                    f"frame {frame.seq}: {frame.data.shape[-1]} channels, the board has "
                    f"{self.channels}: skipped",
                    file=sys.stderr,
                )
                continue
            data = frame.data if self.order == [0, 1] else frame.data[:, self.order]
            r = records(self.pipe.process(np.ascontiguousarray(data)))
            m = len(r["ca"])
            if not m:
                continue
            t = window_times(m, self.fs, self.n, self.hop, start=self.windows)
            self.windows += m
            block = {"t": t, "ca": r["ca"], "rs": r["rs"], "status": r["solve_status"]}
            if self.calibrated:
                block["x"] = r["x"]
            parts.append(block)
        if not parts:
            return None
        return {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}

    def _estimates(self, data: np.ndarray) -> dict[str, np.ndarray]:
        """The board's own per-window estimates (one row per window)."""
        from selfsense.demod import window_times

        m = len(data)
        t = window_times(m, self.fs, self.n, self.hop, start=self.windows)
        self.windows += m
        ca = data[:, 0].astype(np.float64)
        # the solver's codes: 0 solved, 1 not finite (a board marks a failed window NaN)
        block = {"t": t, "ca": ca, "status": np.where(np.isfinite(ca), 0, 1)}
        if self.value_channels > 1:
            block["command"] = data[:, 1].astype(np.float64)
        return block

    def finish(self, t_host: float) -> dict[str, np.ndarray] | None:
        return None

    def stats(self) -> dict[str, Any]:
        s = self.reader.stats
        return {
            "frames": s.frames,
            "frames_skipped": self.skipped,
            "crc_errors": s.crc_errors,
            "frames_lost": s.frames_lost,
            "duplicates": s.duplicates,
            "restarts": len(s.restarts),
        }

    def stats_text(self) -> str:
        s = self.reader.stats
        return (
            f"{s.frames} frames ({self.skipped} skipped, {s.crc_errors} CRC errors, "
            f"{s.frames_lost} lost, {s.duplicates} duplicated, {len(s.restarts)} restarts)"
        )


class _Text:
    """The authors' firmware line text, stamped with the host's clock on receipt."""

    def __init__(self, reader: Any, unit: str | None, board: Any, cal: Any) -> None:
        self.reader = reader
        self.given_unit = unit
        self.board = board
        self.cal = cal

    @property
    def decided(self) -> bool:
        return self.reader.layout is not None

    @property
    def layout(self) -> str:
        return self.reader.layout or "text"

    @property
    def unit(self) -> str:
        """The one-value layout's unit: the given one, else the firmware's (pF, mm)."""
        from selfsense.io.text import DEFAULT_UNIT

        return self.given_unit or DEFAULT_UNIT.get(self.layout, "")

    def describe(self, why: str) -> str:
        how = self.reader.decided_by
        if self.reader.layout == "phasor":
            layout = "phasor columns theta (deg) |V_Rm| |V_Tot| (V), solved on the board"
        else:
            layout = f"{self.layout} in {self.unit}"
        return f"line text, {layout}" + (f" ({how})" if how and how != "given" else "")

    def columns(self) -> list[str]:
        # decided lazily: a run that names its layout knows its columns now; 'auto' takes
        # the capacitance columns (the phasor layout has the same ones)
        layout = self.reader.layout or "capacitance"
        if layout == "displacement":
            return ["t", "x"]
        return ["t", "ca", *(["x"] if self.cal is not None else []), "status"]

    def units(self) -> dict[str, str]:
        if self.unit != "arbitrary":
            return {}
        return {"x": "arbitrary"} if self.reader.layout == "displacement" else {"ca": "arbitrary"}

    def meta(self) -> dict[str, Any]:
        return {"unit": self.unit if self.reader.layout != "phasor" else None}

    def feed(self, chunk: bytes, t_host: float) -> dict[str, np.ndarray] | None:
        return self._convert(self.reader.feed(chunk, t=t_host))

    def finish(self, t_host: float) -> dict[str, np.ndarray] | None:
        return self._convert(self.reader.finish(t=t_host))

    def _convert(self, samples: list) -> dict[str, np.ndarray] | None:
        from selfsense.io.text import to_si

        if not samples:
            return None
        layout = self.reader.layout
        t = np.array([s.t for s in samples])
        vals = np.array([s.values for s in samples])
        si = to_si(layout, vals, unit=self.given_unit, board=self.board)
        if layout == "displacement":
            return {"t": t, "x": si["x"] if "x" in si else si["x_arbitrary"]}
        ca = si["ca"] if "ca" in si else si["ca_arbitrary"]
        status = si.get("status")
        if status is None:  # one value per line: the board's own reading
            status = np.where(np.isfinite(ca), 0, 1).astype(np.int64)  # 1: NOT_FINITE
        block = {"t": t, "ca": ca, "status": np.asarray(status, np.int64)}
        if self.cal is not None:
            block["x"] = np.asarray(self.cal(ca), dtype=np.float64)
        return block

    def stats(self) -> dict[str, Any]:
        return {"layout": self.reader.layout, **self.reader.stats.as_dict()}

    def stats_text(self) -> str:
        s = self.reader.stats
        return (
            f"{s.lines} lines ({s.readings} readings, {s.malformed} malformed, "
            f"{s.non_finite} not finite)"
        )
