"""Light meters: photometers and colorimeters that measure the display (`quadprobe calibrate`).

Every meter gives a `Reading` per `measure()` (luminance in cd/m^2; CIE XYZ where the meter
measures colour) and raises `MeterError` with a message that names the meter, the port and what
to do, never hangs: every read on a port has a time-out. The drivers speak each meter's serial
dialect exactly (`minolta`: Konica Minolta LS-100, LS-110 and CS-100A; `colorcal`: CRS ColorCAL
MKII); `spotread` bridges to the meters ArgyllCMS knows; `manual` takes readings typed by the
experimenter; `emulator` answers both dialects from
a seeded physical model of a display, for the tests and `calibrate --simulate`.
"""

from __future__ import annotations

from quadprobe.meters.base import Meter, MeterError, Reading

__all__ = ["KINDS", "Meter", "MeterError", "Reading", "open_meter"]


#: The meters by the name `calibrate --meter` takes.
KINDS = ("ls100", "ls110", "cs100a", "colorcal", "spotread", "manual")


def open_meter(kind: str, port: str | None, *, inp: object = None, out: object = None) -> Meter:
    """Return the meter of a kind (`KINDS`, ``ls110`` too) on a port; ``manual`` reads the
    experimenter's readings from `inp` and asks on `out`. Raises MeterError."""
    import sys

    if kind == "manual":
        from quadprobe.meters.manual import ManualEntry

        return ManualEntry(inp or sys.stdin, out or sys.stderr)  # type: ignore[arg-type]
    if port is None:
        raise MeterError(f"the {kind} meter needs --port (a serial port: /dev/ttyUSB0, "
                         "/dev/ttyACM0, COM3)")  # fmt: skip
    if kind in ("ls100", "ls110", "cs100a"):
        from quadprobe.meters.minolta import Minolta

        model = {"ls100": "LS-100", "ls110": "LS-110", "cs100a": "CS-100A"}[kind]
        return Minolta(port, model=model)
    if kind == "colorcal":
        from quadprobe.meters.colorcal import ColorCal

        return ColorCal(port)
    if kind == "spotread":
        from quadprobe.meters.spotread import Spotread

        if not port.isdigit():
            raise MeterError(f"--port {port}: spotread's instrument number (1, 2, ...)")
        return Spotread(int(port))
    raise MeterError(f"no meter {kind!r}: the meters are {', '.join(KINDS)}")
