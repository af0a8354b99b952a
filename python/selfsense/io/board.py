"""The serial frame format of a self-sensing board, its reader and a reference sender.

Frame layout (little-endian), documented for firmware in ``docs/serial-protocol.md``::

    offset  size  field
    0       2     sync: 0xA5 0x5A
    2       1     version: 1
    3       1     kind: 1 = int16 ADC codes, 2 = uint16 ADC codes, 3 = float32 values
    4       1     channels: 1..8
    5       1     reserved: 0
    6       4     seq: frame sequence number (uint32, +1 per frame, wraps at 2**32)
    10      2     count: samples per channel, 1..4096
    12      n     payload: count x channels samples, interleaved (frame-major)
    12 + n  2     CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of bytes 2 .. 12 + n

The reader survives dropped and corrupted bytes: it hunts for the sync word, checks the
header's fields and the CRC, and on any failure discards one byte and hunts again. Missing
frames show up as jumps in ``seq`` and are reported as gaps (with the number of samples
lost), so a caller can restart its detector at the right absolute sample index.
"""

from __future__ import annotations

import binascii
import functools
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from selfsense.errors import ParameterTypeError, ShapeError

SYNC = b"\xa5\x5a"
VERSION = 1
KINDS: dict[int, np.dtype] = {1: np.dtype("<i2"), 2: np.dtype("<u2"), 3: np.dtype("<f4")}
#: The kind of float32 values: a board's own per-window estimates (channel 0 Ca in F,
#: channel 1 the command in V, as ``firmware/`` sends them).
FLOAT32_KIND = 3
MAX_CHANNELS = 8
MAX_COUNT = 4096
_HEADER = struct.Struct("<2sBBBBIH")  # sync, version, kind, channels, reserved, seq, count
HEADER_SIZE = _HEADER.size  # 12
CRC_SIZE = 2


def crc16(data: bytes) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor).

    Parameters
    ----------
    data : bytes
        Bytes to check.

    Returns
    -------
    int
        The CRC; ``crc16(b"123456789") == 0x29B1``.
    """
    return binascii.crc_hqx(data, 0xFFFF)


@dataclass(frozen=True)
class Frame:
    """One decoded frame.

    Attributes
    ----------
    seq : int
        Frame sequence number.
    kind : int
        Payload kind (1 int16 codes, 2 uint16 codes, 3 float32 values).
    data : ndarray
        Samples shaped ``(count, channels)``.
    """

    seq: int
    kind: int
    data: np.ndarray


def _kind_for(dtype: np.dtype) -> int:
    for k, dt in KINDS.items():
        if np.dtype(dtype).newbyteorder("<") == dt:
            return k
    raise ParameterTypeError(
        f"data: dtype {np.dtype(dtype)} cannot be framed; use int16, uint16 or float32",
        parameter="data",
        value=np.dtype(dtype),
    )


def encode_frame(seq: int, data: np.ndarray) -> bytes:
    """Encode one frame (the reference sender's side; firmware does the same in C).

    Parameters
    ----------
    seq : int
        Sequence number (taken modulo 2**32).
    data : ndarray
        Samples shaped ``(count, channels)`` (or ``(count,)`` for one channel) of dtype
        int16, uint16 or float32; ``1 <= count <= 4096``, ``1 <= channels <= 8``.

    Returns
    -------
    bytes
        The frame, sync word to CRC.
    """
    a = np.asarray(data)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2:
        raise ShapeError(
            f"data must be shaped (count, channels), got {a.ndim} dimensions", parameter="data"
        )
    count, channels = a.shape
    if not 1 <= count <= MAX_COUNT:
        raise ShapeError(
            f"data: count = {count} samples per channel is out of range 1..{MAX_COUNT}",
            parameter="data",
            value=count,
        )
    if not 1 <= channels <= MAX_CHANNELS:
        raise ShapeError(
            f"data: channels = {channels} is out of range 1..{MAX_CHANNELS}",
            parameter="data",
            value=channels,
        )
    kind = _kind_for(a.dtype)
    payload = np.ascontiguousarray(a, dtype=KINDS[kind]).tobytes()
    head = _HEADER.pack(SYNC, VERSION, kind, channels, 0, seq & 0xFFFFFFFF, count)
    body = head[2:] + payload
    return head[:2] + body + struct.pack("<H", crc16(body))


@dataclass
class Gap:
    """Frames missing between two received frames.

    Attributes
    ----------
    after_seq : int
        Sequence number of the last frame before the gap.
    frames : int
        Number of frames lost.
    samples : int
        Samples per channel lost (frames x the count of the frame after the gap).
    """

    after_seq: int
    frames: int
    samples: int


@dataclass
class Restart:
    """The sequence numbers started again (a board reset, or the stream rewound).

    Attributes
    ----------
    after_seq : int
        Sequence number of the last frame before the restart.
    seq : int
        Sequence number the stream went on with.
    """

    after_seq: int
    seq: int


@dataclass
class ReaderStats:
    """Counters of a :class:`FrameReader`.

    A frame's sequence number against the last one's (modulo 2**32) says what happened:
    the next number is the normal case; a jump forward (less than 2**31) is a :class:`Gap`
    of lost frames; the same number again is a duplicate, dropped and counted; a number
    behind the last one (a jump of 2**31 or more), or 0 after anything but 2**32 - 1, is a
    :class:`Restart`: the board was reset or the stream rewound, nothing is counted as
    lost, and the frame is kept (a consumer restarts its detector there, as after a gap).
    """

    frames: int = 0
    crc_errors: int = 0
    header_errors: int = 0
    bytes_skipped: int = 0
    duplicates: int = 0
    gaps: list[Gap] = field(default_factory=list)
    restarts: list[Restart] = field(default_factory=list)

    @property
    def frames_lost(self) -> int:
        """Total frames lost in gaps."""
        return sum(g.frames for g in self.gaps)


#: Bytes between two of the reader's prefix-CRC checkpoints.
_CHECKPOINT = 256
#: CRC-16/CCITT-FALSE's generator polynomial with its x**16 term.
_POLY = 0x11021
#: The CRC routine (a module name, so that a test can count the bytes it hashes).
_crc_hqx = binascii.crc_hqx


def _mulmod(a: int, b: int) -> int:
    """``a(x) * b(x) mod G(x)`` over GF(2), ``a`` and ``b`` reduced (16 bits)."""
    p = 0
    while b:
        if b & 1:
            p ^= a
        a <<= 1
        if a & 0x10000:
            a ^= _POLY
        b >>= 1
    return p


@functools.lru_cache(maxsize=4096)
def _xpow(nbytes: int) -> int:
    """``x**(8 * nbytes) mod G(x)``: what a CRC register is multiplied by over ``nbytes``."""
    result, base, n = 1, 0x100, nbytes  # x**8
    while n:
        if n & 1:
            result = _mulmod(result, base)
        base = _mulmod(base, base)
        n >>= 1
    return result


class FrameReader:
    """Incremental, resynchronising decoder of the board's frame stream.

    Feed it bytes as they arrive (any split); it returns the complete, CRC-checked frames
    and keeps what is left for the next call. ``stats`` counts CRC and header errors,
    skipped bytes and gaps in the sequence numbers.

    The work is linear in the bytes fed, whatever they hold: the buffer is consumed by
    an offset (never re-sliced per byte), and a candidate frame's CRC comes from prefix
    CRCs kept every 256 bytes (the CRC is linear, so the CRC of any byte range is the
    prefix CRC at its end combined with the one at its start), so a stream of
    valid-looking headers with bad CRCs costs a bounded amount per candidate instead of a
    pass over the frame each.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self._pos = 0  # first byte of _buf not consumed yet
        # _ck[j]: the zero-initialised CRC register after _buf[: j * _CHECKPOINT]
        self._ck: list[int] = [0]
        self._last_seq: int | None = None
        self.stats = ReaderStats()

    def _checkpoint(self) -> None:
        buf, ck, step = self._buf, self._ck, _CHECKPOINT
        j = len(ck)
        while j * step <= len(buf):
            ck.append(_crc_hqx(buf[(j - 1) * step : j * step], ck[j - 1]))
            j += 1

    def _prefix(self, k: int) -> int:
        j = k // _CHECKPOINT
        return _crc_hqx(self._buf[j * _CHECKPOINT : k], self._ck[j])

    def _crc(self, a: int, b: int) -> int:
        """CRC-16/CCITT-FALSE of ``_buf[a:b]`` from the prefix CRCs (bounded work)."""
        return self._prefix(b) ^ _mulmod(self._prefix(a) ^ 0xFFFF, _xpow(b - a))

    def _compact(self) -> None:
        # drop the consumed bytes once they outnumber the rest: the checkpoints are then
        # rebuilt over what is left, so the copying stays linear in the bytes fed
        if self._pos and self._pos >= len(self._buf) - self._pos:
            del self._buf[: self._pos]
            self._pos = 0
            self._ck = [0]
            self._checkpoint()

    def feed(self, chunk: bytes) -> list[Frame]:
        """Add received bytes; return the frames completed by them.

        Parameters
        ----------
        chunk : bytes
            Bytes from the port (any length, including 0).

        Returns
        -------
        list of Frame
            Decoded frames in arrival order.
        """
        if not isinstance(chunk, (bytes, bytearray, memoryview)):
            raise ParameterTypeError(
                f"chunk: expected bytes, got {type(chunk).__name__}", parameter="chunk"
            )
        buf = self._buf
        buf += chunk
        self._checkpoint()
        out: list[Frame] = []
        pos, stats = self._pos, self.stats
        while True:
            i = buf.find(SYNC, pos)
            if i < 0:
                # keep a trailing 0xA5: it may be the first half of a sync word
                end = len(buf)
                keep = 1 if end > pos and buf[end - 1] == SYNC[0] else 0
                stats.bytes_skipped += end - keep - pos
                pos = end - keep
                break
            stats.bytes_skipped += i - pos
            pos = i
            if len(buf) - pos < HEADER_SIZE:
                break
            _, ver, kind, ch, _res, seq, count = _HEADER.unpack_from(buf, pos)
            if (
                ver != VERSION
                or kind not in KINDS
                or not 1 <= ch <= MAX_CHANNELS
                or not 1 <= count <= MAX_COUNT
            ):
                stats.header_errors += 1
                stats.bytes_skipped += 1
                pos += 1
                continue
            size = HEADER_SIZE + count * ch * KINDS[kind].itemsize + CRC_SIZE
            if len(buf) - pos < size:
                break
            (crc,) = struct.unpack_from("<H", buf, pos + size - CRC_SIZE)
            if crc != self._crc(pos + 2, pos + size - CRC_SIZE):
                stats.crc_errors += 1
                stats.bytes_skipped += 1
                pos += 1
                continue
            payload = bytes(buf[pos + HEADER_SIZE : pos + size - CRC_SIZE])
            data = np.frombuffer(payload, dtype=KINDS[kind]).reshape(count, ch).copy()
            pos += size
            if self._last_seq is not None:
                step = (seq - self._last_seq) & 0xFFFFFFFF
                if step == 0:  # the same frame again: dropped
                    stats.duplicates += 1
                    continue
                if step >= 1 << 31 or (seq == 0 and step != 1):
                    stats.restarts.append(Restart(self._last_seq, seq))
                elif step > 1:
                    stats.gaps.append(Gap(self._last_seq, step - 1, (step - 1) * count))
            self._last_seq = seq
            stats.frames += 1
            out.append(Frame(seq, kind, data))
        self._pos = pos
        self._compact()
        return out

    def read(self, stream, size: int = 4096) -> Iterator[Frame]:
        """Decode frames from a byte stream (a pyserial ``Serial``, a file, a socket file).

        Parameters
        ----------
        stream : object with ``read(n) -> bytes``
            The source; iteration stops when it returns no bytes (end of file, or a
            serial port's read timeout).
        size : int
            Bytes per read.

        Yields
        ------
        Frame
            Decoded frames.
        """
        while True:
            chunk = stream.read(size)
            if not chunk:
                return
            yield from self.feed(chunk)


def open_port(port: str, baudrate: int = 2_000_000, timeout: float = 0.5):
    """Open a serial port with pyserial (installed with the ``serial`` extra).

    Parameters
    ----------
    port : str
        Device, e.g. ``/dev/ttyACM0`` (a Teensy's USB serial ignores ``baudrate``), or a
        pyserial URL such as ``socket://host:port`` (a serial-to-network bridge, or an
        emulated board's UART: qemu's ``-serial tcp:...``).
    baudrate : int
        Line rate, bit/s.
    timeout : float
        Read timeout, s: a read that sees no byte for this long ends iteration.

    Returns
    -------
    serial.Serial
        The open port.
    """
    try:
        import serial
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("reading a board needs pyserial: pip install 'selfsense[serial]'") from e
    if port.startswith("socket://"):
        return SocketPort(port, timeout)
    if "://" in port:
        return serial.serial_for_url(port, baudrate=baudrate, timeout=timeout)
    return serial.Serial(port, baudrate=baudrate, timeout=timeout)


class SocketPort:
    """A ``socket://host:port`` stream read like a serial port.

    pyserial's own ``socket://`` port drops the bytes of a read that meets the end of the
    stream (it raises "socket disconnected" and discards what that read had received), so
    the last frames an emulated board sends before it exits would be lost; here a read
    returns what has arrived and only a read of an already ended stream raises.

    Parameters
    ----------
    url : str
        ``socket://host:port``.
    timeout : float
        Read timeout, s: a read that sees no byte for this long returns ``b""``.
    """

    def __init__(self, url: str, timeout: float) -> None:
        import socket

        host, _, port = url.removeprefix("socket://").rstrip("/").rpartition(":")
        if not host or not port.isdigit():
            raise ValueError(f"{url!r} is not socket://host:port")
        self._sock = socket.create_connection((host.strip("[]"), int(port)), timeout=10.0)
        self._sock.settimeout(timeout)
        self.timeout = timeout

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes: what arrived within the timeout (``b""`` if none).

        Raises
        ------
        ConnectionError
            The other end closed the connection and every byte it sent has been read.
        """
        try:
            data = self._sock.recv(size)
        except TimeoutError:
            return b""
        if not data:
            raise ConnectionError("the other end closed the connection")
        return data

    def close(self) -> None:
        """Close the connection."""
        self._sock.close()
