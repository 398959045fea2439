"""The CRS ColorCAL MKII colorimeter, a USB CDC serial device (any baud rate).

A command is ASCII ending in LF; the meter answers lines ending in LF CR and then its prompt
``>``. ``IDR`` answers ``OK00,...`` with the firmware (third field), the serial number (fifth)
and the firmware build (last); ``MES`` answers ``OK00,X,Y,Z`` in the sensor's raw units;
``r01``, ``r02`` and ``r03`` answer the rows of the 3 x 3 matrix that takes raw values to CIE
XYZ (Y in cd/m^2), each element in Minolta fixed point (v * 10000 for v >= 0, -v * 10000 +
50000 for v < 0); ``UZC`` calibrates the zero (the sensor covered) and answers ``OK00``, or
``ER11`` when light reaches it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quadprobe.meters.base import MeterError, Reading
from quadprobe.meters.port import open_port, read_until


def from_fixed_point(value: int) -> float:
    """Decode a Minolta fixed-point matrix element (module docstring)."""
    if not 0 <= value < 100_000:
        raise ValueError(f"{value} is not a fixed-point matrix element")
    return value / 10000.0 if value < 50000 else (50000.0 - value) / 10000.0


def to_fixed_point(v: float) -> int:
    """Encode a matrix element in Minolta fixed point (the inverse of `from_fixed_point`, to
    1e-4)."""
    k = round(abs(v) * 10000.0)
    if k >= 50000:
        raise ValueError(f"{v} is outside the fixed point's range (|v| < 5)")
    return k if v >= 0 else k + 50000


class ColorCal:
    """A ColorCAL MKII on a serial port (module docstring)."""

    name = "CRS ColorCAL MKII"

    def __init__(self, port: str, *, reply_timeout_s: float = 3.0) -> None:
        self.port = port
        self.timeout = reply_timeout_s
        self._com: Any = open_port(port, what=self.name, timeout_s=0.05, baudrate=115200)
        fields = self._ask("IDR")
        if not fields or fields[0] != "OK00" or len(fields) < 5:
            self.close()
            raise MeterError(
                f"no ColorCAL MKII answers on {port} (its reply to IDR was {fields!r}): is it "
                "plugged in, and is this its port (on Linux /dev/ttyACM<n>)?"
            )
        self.firmware, self.serial_number, self.build = fields[2], fields[4], fields[-1]
        self.matrix = self._matrix()

    def _ask(self, command: str, timeout_s: float | None = None) -> list[str]:
        """Send a command; return its reply's fields (empty: no reply before the time-out)."""
        self._com.reset_input_buffer()
        self._com.write(command.encode("ascii") + b"\n")
        self._com.flush()
        raw = read_until(self._com, (b">",), timeout_s or self.timeout).decode("ascii", "replace")
        lines = [ln.strip() for ln in raw.replace("\r", "\n").split("\n")]
        text = next((ln for ln in lines if ln and ln != ">"), "")
        return text.split(",") if text else []

    def _matrix(self) -> np.ndarray:
        rows = []
        for k in (1, 2, 3):
            fields = self._ask(f"r0{k}")
            try:
                if fields[0] != "OK00" or len(fields) != 4:
                    raise ValueError
                rows.append([from_fixed_point(int(v)) for v in fields[1:]])
            except (ValueError, IndexError):
                self.close()
                raise MeterError(f"{self.name} on {self.port}: row {k} of its calibration "
                                 f"matrix came back as {fields!r}") from None  # fmt: skip
        return np.array(rows, dtype=np.float64)

    def calibrate_zero(self) -> None:
        """Zero the sensor (it must be covered); raise MeterError when light reaches it."""
        fields = self._ask("UZC", timeout_s=max(self.timeout, 10.0))
        if fields[:1] == ["ER11"]:
            raise MeterError(f"{self.name}: light reaches the sensor: cover it for the zero")
        if fields[:1] != ["OK00"]:
            raise MeterError(f"{self.name}: the zero calibration answered {fields!r}")

    def measure(self) -> Reading:
        fields = self._ask("MES")
        if not fields:
            raise MeterError(f"no reply from the {self.name} on {self.port} to a measurement "
                             f"within {self.timeout:g} s")  # fmt: skip
        if fields[0] != "OK00" or len(fields) != 4:
            raise MeterError(f"{self.name}: a measurement answered {','.join(fields)!r}")
        try:
            raw = np.array([float(v) for v in fields[1:]])
        except ValueError:
            raise MeterError(f"{self.name}: {fields!r} holds no X, Y, Z") from None
        x, y, z = (float(v) for v in self.matrix @ raw)
        return Reading(y, (x, y, z))

    def close(self) -> None:
        self._com.close()
