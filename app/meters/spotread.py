"""ArgyllCMS's `spotread` as a bridge to the meters it knows (Debian: `apt-get install argyll`).

Each measurement runs ``spotread -c <instrument> -e -O``: the instrument's port number in
spotread's own list (``spotread -?`` prints it), emissive (a display), one reading and exit.
spotread prints the reading as ``Result is XYZ: X Y Z, ...`` (Y in cd/m^2 in emissive mode);
that line is parsed. A run that fails, prints no result, or outlasts its time-out is a
MeterError with what spotread said.
"""

from __future__ import annotations

import re
import shutil
import subprocess

from quadprobe.meters.base import MeterError, Reading

RESULT = re.compile(r"Result is XYZ:\s*([-+0-9.eE]+)[,\s]+([-+0-9.eE]+)[,\s]+([-+0-9.eE]+)")


def parse_result(text: str) -> tuple[float, float, float] | None:
    """Return the XYZ of spotread's last ``Result is XYZ:`` line (None: there is none)."""
    found = RESULT.findall(text)
    if not found:
        return None
    x, y, z = (float(v) for v in found[-1])
    return x, y, z


class Spotread:
    """A meter read through spotread (module docstring); `instrument` is spotread's number."""

    def __init__(self, instrument: int = 1, *, executable: str = "spotread",
                 timeout_s: float = 60.0) -> None:  # fmt: skip
        found = shutil.which(executable)
        if found is None:
            raise MeterError(f"{executable} is not installed: ArgyllCMS provides it (Debian: "
                             "apt-get install argyll)")  # fmt: skip
        self.executable, self.instrument, self.timeout = found, instrument, timeout_s
        self.name = f"ArgyllCMS spotread, instrument {instrument}"
        self.serial_number: str | None = None

    def measure(self) -> Reading:
        argv = [self.executable, "-c", str(self.instrument), "-e", "-O"]
        try:
            done = subprocess.run(argv, capture_output=True, text=True, timeout=self.timeout,
                                  stdin=subprocess.DEVNULL, check=False)  # fmt: skip
        except subprocess.TimeoutExpired:
            raise MeterError(
                f"{' '.join(argv)} gave no reading within {self.timeout:g} s"
            ) from None
        xyz = parse_result(done.stdout)
        if done.returncode != 0 or xyz is None:
            said = (done.stderr or done.stdout).strip().splitlines()[-3:]
            raise MeterError(f"{' '.join(argv)} exited {done.returncode} without a reading: "
                             f"{' / '.join(said) or 'nothing said'}")  # fmt: skip
        return Reading(xyz[1], xyz)

    def close(self) -> None:
        pass
