"""Konica Minolta LS-100, LS-110 and CS-100A over RS-232.

The line is 4800 baud, 7 data bits, even parity, 2 stop bits. A command is ASCII ending in CR
LF; each reply is one line ending in CR LF: ``OKnn`` (and the values) or ``ERnn``. ``MDS,04``
sets absolute measurement; ``MES`` measures and answers ``OK00,<luminance>`` (the CS-100A adds
its chromaticity: ``OK00,<luminance>,<x>,<y>``). The meter talks only when it was switched on
with F held (a ``[`` at the bottom right of its display); after a first measurement too dim
for it, it stops answering until it is switched off and on again.
"""

from __future__ import annotations

from typing import Any

from quadprobe.meters.base import MeterError, Reading
from quadprobe.meters.port import open_port, read_until

#: The meters' error replies (their manuals' table).
ERRORS = {
    "ER00": "unknown command",
    "ER01": "setting error",
    "ER10": "measuring range over (the patch is outside the meter's range)",
    "ER11": "memory value error",
    "ER19": "display range over",
    "ER20": "EEPROM error (the meter needs repair)",
    "ER30": "battery exhausted",
}
#: The line settings.
LINE = {"baudrate": 4800, "bytesize": 7, "parity": "E", "stopbits": 2}


class MeterRangeError(MeterError):
    """ER10: the patch is outside the meter's measuring range (too dim, or too bright)."""


class Minolta:
    """An LS-100, LS-110 or CS-100A on a serial port (module docstring).

    `reply_timeout_s` bounds each reply (a measurement takes up to about a second at low
    luminance); `attempts` is how often the set-up command is sent before giving up.
    """

    def __init__(self, port: str, *, model: str = "LS-100", reply_timeout_s: float = 4.0,
                 attempts: int = 3) -> None:  # fmt: skip
        self.name = f"Konica Minolta {model}"
        self.serial_number: str | None = None  # the meter does not report one
        self.port = port
        self.timeout = reply_timeout_s
        self._measured = False
        self._com: Any = open_port(port, what=self.name, timeout_s=0.05, **LINE)
        for _ in range(max(1, attempts)):
            reply = self._ask("MDS,04")
            if reply.startswith("OK"):
                return
            if reply in ERRORS:
                self.close()
                raise MeterError(f"{self.name} on {port} refused absolute mode: {ERRORS[reply]}")
        self.close()
        raise MeterError(
            f"no reply from the {self.name} on {port} within {reply_timeout_s:g} s: is it on, "
            "switched on with F held (a '[' at the bottom right of its display), and on this "
            "port?"
        )

    def _ask(self, command: str) -> str:
        self._com.reset_input_buffer()
        self._com.write(command.encode("ascii") + b"\r\n")
        self._com.flush()
        return read_until(self._com, (b"\r\n",), self.timeout).decode("ascii", "replace").strip()

    def measure(self) -> Reading:
        reply = self._ask("MES")
        first = not self._measured
        self._measured = True
        if not reply:
            hint = (
                (
                    " A first measurement of a dim patch makes it stop answering: switch it off "
                    "and on again with F held, and measure a bright patch first."
                )
                if first
                else ""
            )
            raise MeterError(f"no reply from the {self.name} on {self.port} to a measurement "
                             f"within {self.timeout:g} s.{hint}")  # fmt: skip
        code = reply.split(",", 1)[0]
        if code == "ER10":
            raise MeterRangeError(f"{self.name}: {ERRORS['ER10']}")
        if code in ERRORS:
            raise MeterError(f"{self.name}: {ERRORS[code]} ({code})")
        fields = reply.split(",")
        if not code.startswith("OK") or len(fields) < 2:
            raise MeterError(f"{self.name} on {self.port} answered {reply!r} to a measurement")
        try:
            values = [float(v) for v in fields[1:]]
        except ValueError:
            raise MeterError(f"{self.name}: {reply!r} holds no luminance") from None
        lum = values[0]
        if len(values) >= 3 and values[2] > 0:  # the CS-100A's chromaticity x, y
            x, y = values[1], values[2]
            return Reading(lum, (x * lum / y, lum, (1.0 - x - y) * lum / y))
        return Reading(lum)

    def close(self) -> None:
        self._com.close()
