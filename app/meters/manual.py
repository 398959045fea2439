"""Manual entry: the experimenter reads a meter of any kind and types each reading."""

from __future__ import annotations

import math
from typing import TextIO

from quadprobe.meters.base import MeterError, Reading


class ManualEntry:
    """Asks for each reading on `out` and reads it from `inp`: a luminance in cd/m^2 (a number
    of at least 0); anything else is asked again, `q` (or the end of the input) stops."""

    name = "manual entry"
    serial_number = None

    def __init__(self, inp: TextIO, out: TextIO, *, what: str = "the patch") -> None:
        self.inp, self.out, self.what = inp, out, what
        self.count = 0

    def measure(self) -> Reading:
        self.count += 1
        while True:
            print(f"reading {self.count}: luminance of {self.what} in cd/m^2 (q stops): ",
                  end="", file=self.out, flush=True)  # fmt: skip
            line = self.inp.readline()
            text = line.strip()
            if not line or text.lower() == "q":
                raise MeterError("manual entry stopped before the calibration's last reading")
            try:
                value = float(text)
            except ValueError:
                print(f"  {text!r} is not a number", file=self.out)
                continue
            if not math.isfinite(value) or value < 0:
                print(f"  {text!r}: a luminance is a finite number of at least 0", file=self.out)
                continue
            return Reading(value)

    def close(self) -> None:
        pass
