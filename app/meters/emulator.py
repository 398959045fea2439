"""A display and the meters that measure it, emulated: for the tests and `calibrate --simulate`.

`DisplayModel` is a seeded physical model of a display as a meter sees a patch on it. Each
channel c gives L_c(V) = a_c + (b_c + k_c V)^gamma_c, V the level its DAC shows (8 to 16 bits;
with temporal dithering, a value between two levels shows as their mix over the meter's
integration), a_c the channel's share of the panel's black, b_c its pedestal, k_c the gain that
makes L_c(1) the channel's maximum. The channels add, less `non_additivity` times what the
weaker channels give together (a shared supply sagging); to them come the flare (light the
screen scatters back) and the ambient light it reflects. At switch-on the luminance is short by
`drift`, recovering with time constant `drift_tau_s` (warm-up). The meter adds Gaussian noise
(proportional and absolute), and below `range_min_cd_m2` its range is over. Chromaticities are
sRGB's primaries and D65 for the black, flare and ambient light.

`EmulatedMeter` answers a meter's serial dialect (`minolta`, `colorcal`) on a pseudo-terminal,
so the drivers run exactly as on hardware: the same port settings (a Minolta emulation answers
only at 4800 baud with 2 stop bits; a pseudo-terminal cannot hold 7 data bits and even parity,
which the tests read off the driver's port), the same framing, the same errors,
the LS-100's refusal to answer after a first measurement too dim for it.
"""

from __future__ import annotations

import contextlib
import math
import os
import select
import termios
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

#: CIE xy of sRGB's primaries and of D65.
PRIMARIES_XY = ((0.64, 0.33), (0.30, 0.60), (0.15, 0.06))
WHITE_XY = (0.3127, 0.3290)


def xyz_of(luminance: float, xy: tuple[float, float]) -> NDArray[np.float64]:
    """Return CIE XYZ of a luminance (Y) at a chromaticity."""
    x, y = xy
    return np.array([x * luminance / y, luminance, (1.0 - x - y) * luminance / y])


@dataclass
class DisplayModel:
    """A display as a meter sees a patch on it (module docstring). Levels are 0..1 per channel
    at the output's own precision; `show` sets the patch, `measure` reads it."""

    gamma: tuple[float, float, float] = (2.2, 2.2, 2.2)
    max_cd_m2: tuple[float, float, float] = (21.3, 71.5, 7.2)
    pedestal: tuple[float, float, float] = (0.02, 0.02, 0.02)
    black_cd_m2: float = 0.3
    flare_cd_m2: float = 0.05
    ambient_cd_m2: float = 0.0
    non_additivity: float = 0.0
    dac_bits: int = 8
    dithering: bool = False
    drift: float = 0.0
    drift_tau_s: float = 600.0
    noise_rel: float = 0.0
    noise_abs_cd_m2: float = 0.0
    range_min_cd_m2: float = 0.0
    #: how long one measurement takes on the model's clock (s)
    integration_s: float = 1.0
    seed: int = 0
    #: seconds since switch-on; default: a clock that moves on by `integration_s` a reading
    clock: Callable[[], float] | None = None
    patch: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: a meter pointed at a real screen: called at each measurement for the levels (0..1 per
    #: channel, as the DAC gets them) of the pixels under the meter, e.g. grabbed from the X
    #: server showing the lab window; None: the patch `show` set
    watch: Callable[[], tuple[float, float, float]] | None = None
    _t: float = field(default=0.0, repr=False)

    def __post_init__(self) -> None:
        for g in self.gamma:
            if not 1.0 <= g <= 4.0:
                raise ValueError(f"gamma {g}: a display's is 2.0 to 2.6 (1 to 4 accepted)")
        if not 1 <= self.dac_bits <= 16:
            raise ValueError(f"dac_bits {self.dac_bits}: 1 to 16")
        if not 0.0 <= self.drift < 1.0:
            raise ValueError(f"drift {self.drift}: the share of luminance short at switch-on, "
                             "from 0 to below 1")  # fmt: skip
        self._rng = np.random.default_rng(self.seed)
        total = sum(self.max_cd_m2)
        self._black = tuple(self.black_cd_m2 * m / total for m in self.max_cd_m2)
        self._gain = tuple((m - a) ** (1.0 / g) - b for m, a, g, b in
                           zip(self.max_cd_m2, self._black, self.gamma, self.pedestal,
                               strict=True))  # fmt: skip

    def show(self, rgb: tuple[float, float, float]) -> None:
        """Set the patch the meter points at: each channel's level, 0..1."""
        if any(not (math.isfinite(v) and 0.0 <= v <= 1.0) for v in rgb):
            raise ValueError(f"levels {rgb}: each from 0 to 1")
        self.patch = (float(rgb[0]), float(rgb[1]), float(rgb[2]))

    def wait(self, seconds: float) -> None:
        """Let time pass on the model's own clock (the warm-up goes on)."""
        self._t += max(0.0, seconds)

    def now(self) -> float:
        return float(self.clock()) if self.clock is not None else self._t

    def channel(self, c: int, level: float) -> float:
        """The luminance of channel c at a DAC level (0..1, exact: no quantisation)."""
        return float(self._black[c] + (self.pedestal[c] + self._gain[c] * level) ** self.gamma[c])

    def shown(self, c: int, value: float) -> float:
        """The luminance channel c gives for a value: quantised by the DAC, or dithered between
        its two nearest levels (their mix over the integration)."""
        top = (1 << self.dac_bits) - 1
        x = value * top
        lo = math.floor(x + 1e-9)
        if not self.dithering:
            return self.channel(c, round(x) / top)
        frac = min(max(x - lo, 0.0), 1.0)
        hi = min(lo + 1, top)
        return (1.0 - frac) * self.channel(c, lo / top) + frac * self.channel(c, hi / top)

    def true_xyz(self) -> NDArray[np.float64]:
        """CIE XYZ of the patch now, before the meter's noise."""
        parts = [self.shown(c, v) - self._black[c] for c, v in enumerate(self.patch)]
        if self.non_additivity:
            lost = self.non_additivity * (sum(parts) - max(parts))
            scale = (sum(parts) - lost) / sum(parts) if sum(parts) > 0 else 1.0
            parts = [p * scale for p in parts]
        warm = 1.0 - self.drift * math.exp(-self.now() / self.drift_tau_s)
        xyz = sum((xyz_of(p * warm, xy) for p, xy in zip(parts, PRIMARIES_XY, strict=True)),
                  start=np.zeros(3))  # fmt: skip
        rest = self.black_cd_m2 * warm + self.flare_cd_m2 + self.ambient_cd_m2
        return xyz + xyz_of(rest, WHITE_XY)

    def measure(self) -> NDArray[np.float64] | None:
        """One reading of the patch (XYZ with the meter's noise), or None where its range is
        over; the model's own clock moves on by the integration time."""
        if self.watch is not None:
            self.show(self.watch())
        xyz = self.true_xyz()
        self._t += self.integration_s
        if xyz[1] < self.range_min_cd_m2:
            return None
        sd = np.hypot(self.noise_rel * xyz, self.noise_abs_cd_m2)
        return xyz + self._rng.normal(0.0, 1.0, 3) * sd


class EmulatedMeter:
    """A meter's dialect on a pseudo-terminal, answered from a display model: open `port`
    with the driver. `dialect` is ``minolta`` (LS-100; ``cs100a`` adds chromaticity) or
    ``colorcal``."""

    def __init__(
        self, model: DisplayModel, dialect: str = "minolta", *, sulks_below_cd_m2: float = 0.0,
        serial_number: str = "E18237",
    ) -> None:  # fmt: skip
        if dialect not in ("minolta", "cs100a", "colorcal"):
            raise ValueError(f"dialect {dialect!r}: minolta, cs100a or colorcal")
        self.model, self.dialect = model, dialect
        self.sulks_below = sulks_below_cd_m2
        self.serial_number = serial_number
        self._master, self._slave = os.openpty()
        self.port = os.ttyname(self._slave)
        self.commands: list[str] = []  # what the driver sent, in order
        self._sulking = False
        self._measured = False
        # the colorimeter's raw units: XYZ = M raw, with M near the identity (its elements
        # as the meter stores them: fixed point, 1e-4)
        self.matrix = np.array([[1.0214, 0.0231, -0.0105], [0.0112, 0.9875, 0.0067],
                                [-0.0043, 0.0156, 1.0532]])  # fmt: skip
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _line_ok(self) -> bool:
        """Whether the port is set as the meter's line is (a Minolta's: 4800 baud, 2 stop
        bits; a pseudo-terminal keeps 8 data bits and no parity whatever is asked, so those two
        are the driver's to check: `tests/test_meters.py` reads them off its port)."""
        if self.dialect == "colorcal":
            return True
        _, _, cflag, _, _, ospeed, _ = termios.tcgetattr(self._slave)
        return ospeed == termios.B4800 and bool(cflag & termios.CSTOPB)

    def _serve(self) -> None:
        buf = b""
        end = b"\n" if self.dialect == "colorcal" else b"\r\n"
        while not self._stop.is_set():
            ready, _, _ = select.select([self._master], [], [], 0.05)
            if not ready:
                continue
            try:
                buf += os.read(self._master, 1024)
            except OSError:
                return
            while end in buf:
                line, buf = buf.split(end, 1)
                reply = self._answer(line.decode("ascii", "replace").strip())
                if reply is not None:
                    os.write(self._master, reply)

    def _answer(self, command: str) -> bytes | None:
        self.commands.append(command)
        if self.dialect == "colorcal":
            return (self._colorcal(command) + "\n\r>").encode("ascii")
        if self._sulking or not self._line_ok():
            return None  # a meter sulking, or a line it cannot read: silence
        reply = self._minolta(command)
        return (reply + "\r\n").encode("ascii") if reply else None

    def _minolta(self, command: str) -> str:
        if command == "MDS,04":
            return "OK00"
        if command != "MES":
            return "ER00"
        xyz = self.model.measure()
        first = not self._measured
        self._measured = True
        y = None if xyz is None else float(xyz[1])
        if first and (y is None or y < self.sulks_below):
            self._sulking = True  # no reply now, nor after
            return ""
        if xyz is None or y is None:
            return "ER10"
        if self.dialect == "cs100a":
            s = float(xyz.sum())
            return f"OK00,{y:.5g},{xyz[0] / s:.4f},{xyz[1] / s:.4f}"
        return f"OK00,{y:.5g}"

    def _colorcal(self, command: str) -> str:
        from quadprobe.meters.colorcal import to_fixed_point

        if command == "IDR":
            return f"OK00,1,V5.20,2,{self.serial_number},0,887"
        if command in ("r01", "r02", "r03"):
            row = self.matrix[int(command[2]) - 1]
            return "OK00," + ",".join(str(to_fixed_point(v)) for v in row)
        if command == "UZC":
            return "ER11" if float(self.model.true_xyz()[1]) > 0.01 else "OK00"
        if command == "MES":
            xyz = self.model.measure()
            if xyz is None:
                return "ER10"
            raw = np.linalg.solve(self.matrix, xyz)
            return "OK00," + ",".join(f"{v:.6g}" for v in raw)
        return "ER00"

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> EmulatedMeter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
