"""A serial port with time-outs on every read: lines and prompts as the meters frame them."""

from __future__ import annotations

import time
from typing import Any

from quadprobe.meters.base import MeterError


def open_port(port: str, *, what: str, timeout_s: float, **settings: Any) -> Any:
    """Open a port (a device such as /dev/ttyUSB0, or any pyserial URL: ``socket://``,
    ``loop://``) with these line settings; raise MeterError naming it when it cannot open."""
    import serial

    try:
        return serial.serial_for_url(port, timeout=timeout_s, write_timeout=timeout_s,
                                     **settings)  # fmt: skip
    except (serial.SerialException, OSError, ValueError) as exc:
        raise MeterError(f"{what}: cannot open port {port}: {exc}") from None


def read_until(com: Any, ends: tuple[bytes, ...], timeout_s: float) -> bytes:
    """Read until the bytes end with one of `ends`, or `timeout_s` passes (what came back, maybe
    nothing)."""
    deadline = time.monotonic() + timeout_s
    got = bytearray()
    while time.monotonic() < deadline:
        chunk = com.read(1)
        if chunk:
            got += chunk
            if any(got.endswith(e) for e in ends):
                break
    return bytes(got)


def list_ports() -> list[str]:
    """Return the serial ports of this machine (USB adapters and CDC devices first)."""
    from serial.tools import list_ports as lp

    ports = [p.device for p in lp.comports()]
    return sorted(ports, key=lambda d: (not ("USB" in d or "ACM" in d), d))
