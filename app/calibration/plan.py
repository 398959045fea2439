"""The order of a calibration's measurements: a function of its seed and sizes alone, so that a
resumed calibration continues the same plan.

Each of the gray ramp and the red, green and blue channels is measured at `levels` codes from 0
to 255 (the ends among them), all in one random order, with white measured again every
`white_every` steps (and first and last) to follow the display's drift. The validation levels
are gray targets spread over the luminance range, shown through the fitted table after the
fit; they are planned there (`validation_targets`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: What a step shows: a gray level, one channel's level, or white (the drift reference).
CHANNELS = ("gray", "red", "green", "blue")


@dataclass(frozen=True)
class Step:
    """One measurement: its kind (a channel of `CHANNELS`, or ``white``) and its 8-bit code."""

    kind: str
    code: int

    def rgb(self) -> tuple[int, int, int]:
        """The patch's codes."""
        if self.kind in ("gray", "white", "validate"):
            return (self.code, self.code, self.code)
        k = CHANNELS.index(self.kind) - 1
        return tuple(self.code if i == k else 0 for i in range(3))  # type: ignore[return-value]


def level_codes(levels: int) -> list[int]:
    """Return `levels` codes spread evenly from 0 to 255 (rounded; distinct)."""
    if not 5 <= levels <= 256:
        raise ValueError(f"{levels} levels: from 5 to 256")
    return sorted({round(255 * k / (levels - 1)) for k in range(levels)})


def plan(levels: int = 17, *, white_every: int = 10, seed: int = 0,
         channels: tuple[str, ...] = CHANNELS) -> list[Step]:  # fmt: skip
    """Return the measurement steps (module docstring); `channels`: those measured (through an
    output beyond 8 bits, gray alone)."""
    if white_every < 1:
        raise ValueError("white is measured again at least every step")
    rng = np.random.default_rng([seed, 0xCA1])
    steps = [Step(kind, code) for kind in channels for code in level_codes(levels)]
    order = rng.permutation(len(steps))
    out = [Step("white", 255)]
    for k, i in enumerate(order, start=1):
        out.append(steps[i])
        if k % white_every == 0:
            out.append(Step("white", 255))
    if out[-1].kind != "white":
        out.append(Step("white", 255))
    return out


def validation_targets(count: int, black: float) -> list[float]:
    """Return `count` relative luminances for the validation: evenly spaced in L^(1/2.2) from
    just above the table's black (relative) to 1, so that the low end gets its share."""
    if count < 2:
        raise ValueError("two validation levels at least")
    u = np.linspace(0.0, 1.0, count)
    lo = black ** (1 / 2.2)
    return [float((lo + (1 - lo) * x) ** 2.2) for x in u]
