"""The experiment file's value types and the base of every section's model: what the schema's
models (`quadprobe.config.models`) and each task's section (`quadprobe.tasks`) share.

Every number is strict (`true` is not 1, "2" is not 2) and finite (no .nan or .inf), within the
bounds of `quadprobe.config.limits`.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, Strict

from quadprobe.config.limits import ANGLE_DEG, LENGTH_PX, MAX_PHASE_S, POSITION_PX
from quadprobe.ids import SAFE_ID

# --- numbers: finite, never a boolean, within bounds no real study reaches (limits) -------

#: A strict finite float (an int is accepted; a bool, a string, .nan or .inf are not).
Finite = Annotated[float, Strict(), Field(allow_inf_nan=False)]
#: A strict integer (not a bool, not 2.0).
Count = Annotated[int, Strict()]


Unit = Annotated[Finite, Field(ge=0.0, le=1.0)]
Real = Finite
Length = Annotated[Finite, Field(ge=LENGTH_PX[0], le=LENGTH_PX[1])]
Position = Annotated[Finite, Field(ge=-POSITION_PX, le=POSITION_PX)]
Angle = Annotated[Finite, Field(ge=-ANGLE_DEG, le=ANGLE_DEG)]
Seconds = Annotated[Finite, Field(ge=0.0, le=MAX_PHASE_S)]
MarkSize = Annotated[Finite, Field(gt=0.0, le=1e4)]
#: The width (px) of a mark's outline on each side; 0: none.
OutlineWidth = Annotated[Finite, Field(ge=0.0, le=20.0)]
Flag = Annotated[bool, Strict()]
#: Ids reach file names and CSV cells: a letter or digit first, so none reads as a formula.
Id = Annotated[str, Field(pattern=SAFE_ID)]


class StrictModel(BaseModel):
    """A section of the experiment file: unknown keys are errors; values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True)
