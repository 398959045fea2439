"""The rows of a session file: one record type per layout, and the layouts.

The columns of a gauge session are the fields of `TrialRecord`, in order;
`data_schema/trial.schema.json` is generated from it. A stereo session's file has the layout
`STEREO`: the same columns with each eye's image of the probe and its disparities
(`STEREO_COLUMNS`) before `timestamp_utc`, which stays last so that a row cut anywhere cannot
pass as complete (`data_schema/trial-stereo.schema.json`); moving scenes add `MOTION_COLUMNS`,
cast shadows `SHADOW_COLUMNS`, the same way. A file's header says which layout it has. Angles
are degrees; a tilt is empty (null) where the slant is 0 and no tilt exists. Ids in the data
follow `SAFE_ID`, so no cell can start a spreadsheet formula.

The tasks other than the gauge write their own layouts (`SHAPE_INDEX`, `DEPTH_PAIRS`,
`SLANT_2AFC`): rows that begin with `RecordBase` and end with the timing columns and
`timestamp_utc` (`quadprobe.tasks`). Reading and writing the rows is
`quadprobe.session.recording`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from quadprobe.ids import PARTICIPANT_PATTERN, ROW_ID, SAFE_ID
from quadprobe.stimuli.stereo import disparity

if TYPE_CHECKING:
    from quadprobe.config import Experiment

#: `timestamp_utc` as written (milliseconds, UTC): a row cut inside it cannot pass as complete.
TIMESTAMP_PATTERN = r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}\+00:00$"

#: What the session's times count from: only differences within one session mean anything.
SESSION_CLOCK = (
    "s on the session's clock: in `run` the computer's monotonic clock (on Linux, seconds since "
    "it started), in `simulate` a virtual clock from 0 at the start"
)


class RecordBase(BaseModel):
    """What every row of every task begins with: whose trial it is, and where in the session."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    participant: str = Field(pattern=PARTICIPANT_PATTERN)
    session: int = Field(ge=1)
    experiment: str = Field(pattern=SAFE_ID)
    config_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    trial_index: int = Field(ge=0, description="position in the session, from 0")
    block: int = Field(ge=0, description="0: practice; main blocks from 1")
    practice: bool
    scene_id: str = Field(pattern=SAFE_ID)


class ProbeRecord(RecordBase):
    """A row about one probe: its image position and the engine's truth there."""

    probe_id: str = Field(pattern=ROW_ID)
    probe_x_px: float = Field(description="image x of the probe; the screen's left edge is 0")
    probe_y_px: float = Field(description="image y of the probe; the screen's top edge is 0")
    true_point_x_px: float = Field(description="the probed surface point, eye frame (px)")
    true_point_y_px: float
    true_point_z_px: float = Field(description="depth along the line of sight (px)")
    true_normal_x: float
    true_normal_y: float
    true_normal_z: float
    true_slant_deg: float
    true_tilt_deg: float | None


class TrialRecord(ProbeRecord):
    """One completed trial: a row of the session CSV (fields in column order)."""

    true_slant_axis_deg: float
    true_tilt_axis_deg: float | None
    response_normal_x: float
    response_normal_y: float
    response_normal_z: float
    response_slant_deg: float
    response_tilt_deg: float | None
    response_slant_axis_deg: float
    response_tilt_axis_deg: float | None
    angular_error_deg: float = Field(ge=0, le=180)
    gauge_initial_slant_deg: float = Field(description="view convention")
    gauge_initial_tilt_deg: float | None = Field(description="view convention")
    rt_s: float = Field(ge=0, description="from the gauge's appearance to the confirming key")
    stimulus_onset_s: float = Field(
        description=f"{SESSION_CLOCK}, at the first frame of the stimulus"
    )
    response_s: float = Field(description=f"{SESSION_CLOCK}, at the confirming key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")
    timestamp_utc: str = Field(
        pattern=TIMESTAMP_PATTERN, description="ISO 8601 (UTC, milliseconds), when the row was made"
    )


class StereoTrialRecord(TrialRecord):
    """One completed trial of a stereo session: `TrialRecord` and each eye's image of the probe.

    Images are on each eye's screen (image pixels, x right, y down; `quadprobe.stimuli.stereo`);
    disparities are right minus left: a positive horizontal one is uncrossed (behind the screen).
    """

    left_x_px: float = Field(description="the probe point's image on the left eye's screen")
    left_y_px: float
    right_x_px: float = Field(description="the probe point's image on the right eye's screen")
    right_y_px: float
    disparity_x_px: float = Field(description="horizontal disparity, right minus left (px)")
    disparity_y_px: float = Field(description="vertical disparity, right minus left (px)")
    disparity_x_arcmin: float = Field(description="horizontal disparity, relative to the screen")
    disparity_y_arcmin: float = Field(description="vertical disparity (arcmin)")


class _MotionColumns(BaseModel):
    """What a session with moving scenes adds to each trial: how its frames went."""

    frames_shown: int = Field(ge=0, description="frames of the stimulus and the gauge")
    worst_frame_ms: float | None = Field(
        ge=0,
        description="the slowest of those frames' render and overlay, wall time (ms); empty "
        "for a scene that does not move",
    )


class MotionTrialRecord(TrialRecord, _MotionColumns):
    """One completed trial of a session with moving scenes."""


class StereoMotionTrialRecord(StereoTrialRecord, _MotionColumns):
    """One completed trial of a stereo session with moving scenes."""


class _ShadowColumns(BaseModel):
    """What a session whose scenes cast shadows adds to each trial: the probe point's light."""

    probe_in_shadow: bool = Field(
        description="the probe point is in cast shadow (at the reference pose): the ray from "
        "it towards the light meets a surface of the scene first"
    )
    probe_light_angle_deg: float = Field(
        ge=0.0, le=180.0,
        description="angle between the probe's normal and the direction to the light (deg): "
        "below 90 on the lit side, 90 on the terminator, above 90 turned away from the light",
    )  # fmt: skip


class ShadowTrialRecord(TrialRecord, _ShadowColumns):
    """One completed trial of a session whose scenes cast shadows."""


class StereoShadowTrialRecord(StereoTrialRecord, _ShadowColumns):
    """One completed trial of a stereo session whose scenes cast shadows."""


class MotionShadowTrialRecord(MotionTrialRecord, _ShadowColumns):
    """One completed trial of a session with moving scenes that cast shadows."""


class StereoMotionShadowTrialRecord(StereoMotionTrialRecord, _ShadowColumns):
    """One completed trial of a stereo session with moving scenes that cast shadows."""


Category = Literal["cup", "rut", "saddle", "ridge", "cap"]


class _Timing(BaseModel):
    """How the response went, and when the row was made (`timestamp_utc` stays last)."""

    rt_s: float = Field(ge=0, description="from the response screen's first frame to the key")
    stimulus_onset_s: float = Field(
        description=f"{SESSION_CLOCK}, at the first frame of the stimulus"
    )
    response_s: float = Field(description=f"{SESSION_CLOCK}, at the response key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")
    timestamp_utc: str = Field(
        pattern=TIMESTAMP_PATTERN, description="ISO 8601 (UTC, milliseconds), when the row was made"
    )


class ShapeTrialRecord(ProbeRecord, _Timing):
    """One trial of the shape_index task: the shape category chosen for the surface at the
    probe, and the engine's exact curvatures there (`quadprobe.stimuli.curvature`)."""

    k1_per_px: float = Field(
        description="the larger principal curvature, signed by the side "
        "the eye sees: positive bending away from the eye (1/px)"
    )
    k2_per_px: float = Field(description="the smaller principal curvature (1/px)")
    shape_index: float = Field(
        ge=-1.0,
        le=1.0,
        description="(2/pi) atan2(k1 + k2, k1 - k2): 1 cap, 0.5 ridge, 0 saddle, -0.5 rut, -1 cup",
    )
    curvedness_per_px: float = Field(ge=0.0, description="sqrt((k1^2 + k2^2) / 2) (1/px)")
    true_category: Category = Field(description="the category of the true shape index")
    response_category: Category = Field(description="the category the observer chose")
    correct: bool = Field(description="response_category is true_category")


class DepthPairTrialRecord(RecordBase, _Timing):
    """One trial of the depth_pairs task: which of two points of a scene looked closer.

    Depth is the point's z in the eye frame (px, along the optical axis from the eye's plane);
    the closer point is the one of smaller depth."""

    probe_a_id: str = Field(pattern=ROW_ID, description="the point labelled A (blinks first)")
    probe_b_id: str = Field(pattern=ROW_ID, description="the point labelled B")
    a_x_px: float = Field(description="image x of A; the screen's left edge is 0")
    a_y_px: float = Field(description="image y of A; the screen's top edge is 0")
    b_x_px: float
    b_y_px: float
    a_point_x_px: float = Field(description="A's surface point, eye frame (px)")
    a_point_y_px: float
    a_point_z_px: float = Field(description="A's depth (px)")
    b_point_x_px: float
    b_point_y_px: float
    b_point_z_px: float = Field(description="B's depth (px)")
    depth_difference_px: float = Field(
        description="B's depth minus A's: positive where A is closer"
    )
    true_closer: Literal["a", "b"] | None = Field(
        description="the closer point; empty where both are at one depth (to 1e-9 px)"
    )
    response_closer: Literal["a", "b"] = Field(description="the point the observer chose")
    correct: bool | None = Field(
        description="response_closer is true_closer (empty: no true answer)"
    )


class SlantTrialRecord(RecordBase, _Timing):
    """One trial of the slant_2afc task: the standard and a comparison patch, one after the
    other; which looked more slanted. `scene_id` is the standard's scene; slants and tilts are
    the patches' at their centres (view convention)."""

    procedure_id: str = Field(
        pattern=ROW_ID,
        description="<standard>.q<k>: the k-th QUEST+ "
        "procedure of the standard; <standard>.catch: a catch trial",
    )
    procedure_trial: int | None = Field(
        ge=0, description="the trial's place in its procedure, from 0 (empty: catch or practice)"
    )
    catch: bool = Field(
        description="a catch or practice trial: the largest difference, of "
        "random sign, informing no procedure"
    )
    standard_slant_deg: float = Field(ge=0.0, lt=90.0)
    standard_tilt_deg: float
    difference_deg: float = Field(description="the comparison's slant minus the standard's")
    comparison_slant_deg: float = Field(ge=0.0, lt=90.0)
    comparison_first: bool = Field(description="the comparison was shown in the first interval")
    response_interval: int = Field(
        ge=1, le=2, description="the interval (1 or 2) chosen as more slanted"
    )
    chose_comparison: bool = Field(description="the comparison was chosen as more slanted")
    correct: bool | None = Field(
        description="the more slanted patch was chosen (empty: equal slants)"
    )
    posterior_pse_deg: float | None = Field(
        description="the procedure's posterior mean of the point of subjective equality after "
        "this trial (empty: catch or practice)"
    )
    posterior_sigma_deg: float | None = Field(
        gt=0.0, description="the procedure's posterior mean of sigma (the JND is 0.674 sigma)"
    )


#: The columns a stereo session adds (the same names as the probes table's).
STEREO_COLUMNS: tuple[str, ...] = tuple(
    c for c in StereoTrialRecord.model_fields if c not in TrialRecord.model_fields
)


def stereo_values(exp: Experiment, point: NDArray[np.float64]) -> dict[str, float]:
    """Return `STEREO_COLUMNS` for a point of a stereo experiment: each eye's image of it on
    that eye's screen and the disparities (`quadprobe.stimuli.stereo`: right minus left;
    positive = uncrossed, behind the screen). The probes table and the trial CSV share it."""
    stereo = exp.display.stereo
    if stereo is None:
        raise ValueError(f"experiment {exp.name!r} has no stereo display")
    d = disparity(point, exp.view_camera, stereo.half_px)
    values = (*d.left_xy, *d.right_xy, d.x_px, d.y_px, d.x_arcmin, d.y_arcmin)
    return dict(zip(STEREO_COLUMNS, (float(v) for v in values), strict=True))


#: The columns a session with moving scenes adds.
MOTION_COLUMNS: tuple[str, ...] = tuple(_MotionColumns.model_fields)
#: The columns a session whose scenes cast shadows adds.
SHADOW_COLUMNS: tuple[str, ...] = tuple(_ShadowColumns.model_fields)


@dataclass(frozen=True)
class Layout:
    """The columns of a session file, and the record type of its rows."""

    name: str
    record: type[RecordBase]
    columns: tuple[str, ...]

    @property
    def header(self) -> bytes:
        return (",".join(self.columns) + "\n").encode("ascii")

    def has(self, columns: tuple[str, ...]) -> bool:
        """Whether this layout holds these columns (`STEREO_COLUMNS`, `MOTION_COLUMNS`,
        `SHADOW_COLUMNS`)."""
        return set(columns) <= set(self.columns)


COLUMNS: tuple[str, ...] = tuple(TrialRecord.model_fields)
HEADER = (",".join(COLUMNS) + "\n").encode("ascii")
MONOCULAR = Layout("monocular", TrialRecord, COLUMNS)
STEREO = Layout("stereo", StereoTrialRecord, (*COLUMNS[:-1], *STEREO_COLUMNS, COLUMNS[-1]))
MOTION = Layout("motion", MotionTrialRecord, (*COLUMNS[:-1], *MOTION_COLUMNS, COLUMNS[-1]))
STEREO_MOTION = Layout(
    "stereo-motion",
    StereoMotionTrialRecord,
    (*COLUMNS[:-1], *STEREO_COLUMNS, *MOTION_COLUMNS, COLUMNS[-1]),
)


def _with_shadows(layout: Layout, record: type[TrialRecord]) -> Layout:
    name = "shadow" if layout is MONOCULAR else f"{layout.name}-shadow"
    return Layout(name, record, (*layout.columns[:-1], *SHADOW_COLUMNS, layout.columns[-1]))


SHADOW = _with_shadows(MONOCULAR, ShadowTrialRecord)
STEREO_SHADOW = _with_shadows(STEREO, StereoShadowTrialRecord)
MOTION_SHADOW = _with_shadows(MOTION, MotionShadowTrialRecord)
STEREO_MOTION_SHADOW = _with_shadows(STEREO_MOTION, StereoMotionShadowTrialRecord)


def _task_layout(name: str, record: type[RecordBase]) -> Layout:
    timing = tuple(_Timing.model_fields)
    own = tuple(c for c in record.model_fields if c not in timing)
    return Layout(name, record, (*own, *timing))


#: The tasks other than the gauge, one layout each (monocular, still scenes).
SHAPE_INDEX = _task_layout("shape_index", ShapeTrialRecord)
DEPTH_PAIRS = _task_layout("depth_pairs", DepthPairTrialRecord)
SLANT_2AFC = _task_layout("slant_2afc", SlantTrialRecord)
TASK_LAYOUTS = {"shape_index": SHAPE_INDEX, "depth_pairs": DEPTH_PAIRS, "slant_2afc": SLANT_2AFC}
LAYOUTS = (MONOCULAR, STEREO, MOTION, STEREO_MOTION, SHADOW, STEREO_SHADOW, MOTION_SHADOW,
           STEREO_MOTION_SHADOW, SHAPE_INDEX, DEPTH_PAIRS, SLANT_2AFC)  # fmt: skip


def layout_of(record: RecordBase) -> Layout:
    """Return the layout a record is written in."""
    return next(lay for lay in LAYOUTS if type(record) is lay.record)


def layout_for(*, stereo: bool, motion: bool, shadows: bool = False) -> Layout:
    """Return the layout of a session: stereo columns for a stereo display, motion columns when
    any scene moves, shadow columns when any scene casts shadows (in that order, before
    timestamp_utc)."""
    base = {(False, False): MONOCULAR, (True, False): STEREO, (False, True): MOTION,
            (True, True): STEREO_MOTION}[(stereo, motion)]  # fmt: skip
    if not shadows:
        return base
    return next(lay for lay in LAYOUTS if lay.name == ("shadow" if base is MONOCULAR
                                                       else f"{base.name}-shadow"))  # fmt: skip
