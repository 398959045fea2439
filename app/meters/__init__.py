"""Light meters: photometers and colorimeters that measure the display (`quadprobe calibrate`).

Every meter gives a `Reading` per `measure()` (luminance in cd/m^2; CIE XYZ where the meter
measures colour) and raises `MeterError` with a message that names the meter, the port and what
to do, never hangs: every read on a port has a time-out. The drivers speak each meter's serial
dialect exactly (`minolta`: Konica Minolta LS-100, LS-110 and CS-100A; `colorcal`: CRS ColorCAL
MKII); `manual` takes readings typed by the experimenter; `emulator` answers both dialects from
a seeded physical model of a display, for the tests and `calibrate --simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


class MeterError(RuntimeError):
    """A meter did not answer, or answered with an error; the message says which and why."""


@dataclass(frozen=True)
class Reading:
    """One measurement: luminance (cd/m^2) and, from a colorimeter, CIE 1931 XYZ (Y is the
    luminance)."""

    luminance_cd_m2: float
    xyz: tuple[float, float, float] | None = None


class Meter(Protocol):
    """What a calibration needs of a meter."""

    #: the meter's make and model, and its serial number where it reports one
    name: str
    serial_number: str | None

    def measure(self) -> Reading:
        """Take one measurement of what the meter points at."""

    def close(self) -> None:
        """Release the port."""


#: The meters by the name `calibrate --meter` takes.
KINDS = ("ls100", "cs100a", "colorcal", "manual")
