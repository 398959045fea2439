"""What every meter shares: its reading, its errors, and what a calibration needs of it."""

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

    @property
    def name(self) -> str:
        """The meter's make and model."""

    @property
    def serial_number(self) -> str | None:
        """Its serial number, where it reports one."""

    def measure(self) -> Reading:
        """Take one measurement of what the meter points at."""

    def close(self) -> None:
        """Release the port."""
