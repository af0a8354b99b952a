"""Recordings on disk and a real board over a serial port.

* :mod:`selfsense.io.recording`: the recording format (chunked NPZ or CSV with metadata),
  streaming write and read, MATLAB ``.mat`` import; :class:`Recording` is also the one
  type of a time-stamped instrument stream (:meth:`Recording.series`). Files are written
  atomically (``<name>.partial``, renamed when complete); a stopped writer's rows stay in
  the partial file, marked incomplete (``load(..., partial=True)`` reads them).
* :mod:`selfsense.io.tables`: instrument tables (delimited text) as such streams, and the
  seed paper's EMCO C80 recordings.
* :mod:`selfsense.io.board`: the binary frame format a microcontroller board streams ADC
  codes (or capacitance) in, a resynchronising reader and a reference sender.
"""

from selfsense.io.board import Frame, FrameReader, encode_frame
from selfsense.io.recording import (
    Recording,
    RecordingError,
    RecordingWriter,
    from_mat,
    iter_chunks,
    load,
)
from selfsense.io.tables import emco_c80_loads, load_emco_c80, read_csv_recording

__all__ = [
    "Frame",
    "FrameReader",
    "Recording",
    "RecordingError",
    "RecordingWriter",
    "emco_c80_loads",
    "encode_frame",
    "from_mat",
    "iter_chunks",
    "load",
    "load_emco_c80",
    "read_csv_recording",
]
