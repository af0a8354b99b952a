"""A pseudo-terminal fed with a byte stream the way a board sends it, in small writes:
read through pyserial (:func:`fed_port`) or by ``selfsense estimate --serial``
(:func:`run_serial`). Writing starts only once the port is open: pyserial flushes the
input buffer when it opens it, so earlier bytes would be lost."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from unittest import mock


def _send(master: int, stream: bytes, step: int) -> None:
    for i in range(0, len(stream), step):
        os.write(master, stream[i : i + step])


@contextmanager
def fed_port(stream: bytes, step: int, baudrate: int = 115_200) -> Iterator:
    """A pyserial port (0.5 s read timeout) on a pty that receives ``stream``."""
    import tty

    import serial

    master, slave = os.openpty()
    tty.setraw(slave)
    port = serial.Serial(os.ttyname(slave), baudrate=baudrate, timeout=0.5)
    sender = threading.Thread(target=_send, args=(master, stream, step))
    sender.start()
    try:
        yield port
    finally:
        sender.join()
        port.close()
        os.close(master)
        os.close(slave)


def run_serial(stream: bytes, argv: list[str], step: int = 512, delay: float = 0.05) -> int:
    """Exit code of ``selfsense estimate --serial PTY *argv`` with ``stream`` sent."""
    import tty

    import selfsense.io.board as board_io
    from selfsense.cli import main

    master, slave = os.openpty()
    tty.setraw(slave)
    opened = threading.Event()
    real_open = board_io.open_port

    def open_and_signal(*a, **kw):
        port = real_open(*a, **kw)
        opened.set()
        return port

    def send():
        if opened.wait(30):
            time.sleep(delay)
            _send(master, stream, step)

    sender = threading.Thread(target=send)
    sender.start()
    try:
        with mock.patch.object(board_io, "open_port", open_and_signal):
            return main(["estimate", "--serial", os.ttyname(slave), *argv])
    finally:
        opened.set()
        sender.join()
        os.close(master)
        os.close(slave)
