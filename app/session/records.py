"""The rows of a session file, composed from column groups, and the layouts they make.

A row's columns come in groups, each defined once with its types, bounds and descriptions:

=========  ===========================================================================
base       whose trial it is and where in the session (every row of every task)
probe      the probe's image position and the engine's truth there (tasks that probe)
task       the task's own columns: `GAUGE` here; each other task's in its module of
           `quadprobe.tasks`
timing     the response time, the stimulus onset, the response, frames dropped
stereo     each eye's image of the probe and its disparities (a stereo display)
motion     how the frames of a moving scene went (any scene moves)
shadow     the probe point's light (any scene casts shadows)
stamp      `timestamp_utc`, always last: a row cut anywhere cannot pass as complete
=========  ===========================================================================

`compose` joins the groups of a session in that order into a `Layout`: its columns, its
header and the pydantic record type of its rows (`data_schema/trial*.schema.json` are
generated from them). A file's header says which layout it has; the sidecar names its groups.
Every layout composed is known to the reader (`known_layouts`): the gauge's eight here (stereo,
motion and shadow, each present or not), each other task's where its module composes it.
Angles are degrees; a tilt is empty (null) where the slant is 0 and no tilt exists. Ids in the
data follow `SAFE_ID`, so no cell can start a spreadsheet formula. Reading and writing the rows
is `quadprobe.session.recording`.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, create_model

from quadprobe.ids import PARTICIPANT_PATTERN, ROW_ID, SAFE_ID
from quadprobe.stimuli.stereo import disparity

if TYPE_CHECKING:
    from quadprobe.config.domain import Experiment

#: `timestamp_utc` as written (milliseconds, UTC): a row cut inside it cannot pass as complete.
TIMESTAMP_PATTERN = r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{3}\+00:00$"

#: What the session's times count from: only differences within one session mean anything.
SESSION_CLOCK = (
    "s on the session's clock: in `run` the computer's monotonic clock (on Linux, seconds since "
    "it started), in `simulate` a virtual clock from 0 at the start"
)


class Columns(BaseModel):
    """The fields of one column group, in column order (not a row by itself)."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


@dataclass(frozen=True, eq=False)
class ColumnGroup:
    """A group of columns: its name and the model that holds its fields.

    `describes` rewords other groups' columns in the layouts that hold this group (the gauge's
    response time runs from the gauge's appearance, another task's from its response screen).
    """

    name: str
    fields: type[BaseModel]
    describes: Mapping[str, str] = field(default_factory=dict)

    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(self.fields.model_fields)


class RecordBase(BaseModel):
    """What every row of every task begins with: whose trial it is, and where in the session
    (the base group). Every layout's record type is a subclass."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    participant: str = Field(pattern=PARTICIPANT_PATTERN)
    session: int = Field(ge=1)
    experiment: str = Field(pattern=SAFE_ID)
    config_sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    trial_index: int = Field(ge=0, description="position in the session, from 0")
    block: int = Field(ge=0, description="0: practice; main blocks from 1")
    practice: bool
    scene_id: str = Field(pattern=SAFE_ID)


class _Probe(Columns):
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


class _Gauge(Columns):
    """The gauge's setting against the truth (the gauge task's own columns)."""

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


class _Timing(Columns):
    """How the response went."""

    rt_s: float = Field(ge=0, description="from the response screen's first frame to the key")
    stimulus_onset_s: float = Field(
        description=f"{SESSION_CLOCK}, at the first frame of the stimulus"
    )
    response_s: float = Field(description=f"{SESSION_CLOCK}, at the response key")
    frames_dropped: int = Field(ge=0, description="frames later than 1.5 refresh intervals")


class _Stereo(Columns):
    """Each eye's image of the probe: on each eye's screen (image pixels, x right, y down;
    `quadprobe.stimuli.stereo`); disparities are right minus left: a positive horizontal one is
    uncrossed (behind the screen)."""

    left_x_px: float = Field(description="the probe point's image on the left eye's screen")
    left_y_px: float
    right_x_px: float = Field(description="the probe point's image on the right eye's screen")
    right_y_px: float
    disparity_x_px: float = Field(description="horizontal disparity, right minus left (px)")
    disparity_y_px: float = Field(description="vertical disparity, right minus left (px)")
    disparity_x_arcmin: float = Field(description="horizontal disparity, relative to the screen")
    disparity_y_arcmin: float = Field(description="vertical disparity (arcmin)")


class _Motion(Columns):
    """What a session with moving scenes adds to each trial: how its frames went."""

    frames_shown: int = Field(ge=0, description="frames of the stimulus and the gauge")
    worst_frame_ms: float | None = Field(
        ge=0,
        description="the slowest of those frames' render and overlay, wall time (ms); empty "
        "for a scene that does not move",
    )


class _Shadow(Columns):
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


class _Stamp(Columns):
    """When the row was made: the last column of every row."""

    timestamp_utc: str = Field(
        pattern=TIMESTAMP_PATTERN, description="ISO 8601 (UTC, milliseconds), when the row was made"
    )


PROBE = ColumnGroup("probe", _Probe)
GAUGE = ColumnGroup(
    "gauge",
    _Gauge,
    describes={
        "rt_s": "from the gauge's appearance to the confirming key",
        "response_s": f"{SESSION_CLOCK}, at the confirming key",
    },
)
TIMING = ColumnGroup("timing", _Timing)
STEREO_GROUP = ColumnGroup("stereo", _Stereo)
MOTION_GROUP = ColumnGroup("motion", _Motion)
SHADOW_GROUP = ColumnGroup("shadow", _Shadow)
STAMP = ColumnGroup("stamp", _Stamp)
#: The groups every row holds around its task's, and the order of all groups in a row.
BASE = ColumnGroup("base", RecordBase)
ORDER = ("base", "probe", "task", "timing", "stereo", "motion", "shadow", "stamp")
#: Where each group stands in a row (a task's own group stands at "task").
_PLACE = {name: k for k, name in enumerate(ORDER)}

#: The columns a stereo session adds (the same names as the probes table's).
STEREO_COLUMNS = STEREO_GROUP.columns
#: The columns a session with moving scenes adds.
MOTION_COLUMNS = MOTION_GROUP.columns
#: The columns a session whose scenes cast shadows adds.
SHADOW_COLUMNS = SHADOW_GROUP.columns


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


@dataclass(frozen=True, eq=False)
class Layout:
    """The columns of a session file: its groups, in `ORDER`, and the record type of its rows
    (a pydantic model composed from the groups' fields on first use: `record`).

    `schema_order` is the order of the `required` list in the layout's JSON Schema (default:
    the columns'); the layouts older than the groups keep the order their record classes had,
    so that their published schemas stay as they were. JSON Schema gives that order no meaning.
    """

    name: str
    groups: tuple[ColumnGroup, ...]
    record_name: str
    doc: str
    schema_order: tuple[str, ...]

    @cached_property
    def record(self) -> type[RecordBase]:
        """The record type of this layout's rows (its JSON Schema's title is `record_name`)."""
        described = {c: d for g in self.groups for c, d in g.describes.items()}
        fields: dict[str, Any] = {}
        for group in self.groups[1:]:  # the base group is the record type's base class
            for column, info in group.fields.model_fields.items():
                if column in described:
                    info = copy.copy(info)
                    info.description = described[column]
                fields[column] = (info.annotation, info)
        return create_model(self.record_name, __base__=RecordBase, __doc__=self.doc,
                            __module__=__name__, **fields)  # fmt: skip

    @cached_property
    def columns(self) -> tuple[str, ...]:
        return tuple(c for g in self.groups for c in g.columns)

    @property
    def group_names(self) -> tuple[str, ...]:
        """The groups, as the sidecar names them."""
        return tuple(g.name for g in self.groups)

    @cached_property
    def header(self) -> bytes:
        return (",".join(self.columns) + "\n").encode("ascii")

    def row(self, **cells: Any) -> RecordBase:
        """Return a row of this layout, validated (pydantic's ValidationError otherwise)."""
        return self.record(**cells)

    def has(self, group: ColumnGroup) -> bool:
        """Whether this layout holds a group (`STEREO_GROUP`, `MOTION_GROUP`, ...)."""
        return group in self.groups


#: Every layout composed, by name: what the reader knows (`known_layouts`).
_KNOWN: dict[str, Layout] = {}


def compose(
    name: str,
    task: ColumnGroup,
    *,
    record_name: str,
    doc: str,
    probe: bool = True,
    stereo: bool = False,
    motion: bool = False,
    shadow: bool = False,
    schema_order: tuple[str, ...] | None = None,
) -> Layout:
    """Return the layout of a task's rows with these groups, in `ORDER`, and make it known to
    the reader. Composing the same layout again returns the same object; another layout of
    the same name or header is refused (ValueError).

    `record_name` and `doc` name and describe the record type (its JSON Schema's title and
    description); `schema_order` lists group names in the order of the schema's `required`
    list (default: the columns').
    """
    groups = [BASE, task, TIMING, STAMP]
    for wanted, group in ((probe, PROBE), (stereo, STEREO_GROUP), (motion, MOTION_GROUP),
                          (shadow, SHADOW_GROUP)):  # fmt: skip
        if wanted:
            groups.append(group)
    groups.sort(key=lambda g: _PLACE.get(g.name, _PLACE["task"]))
    known = _KNOWN.get(name)
    if known is not None:
        if known.groups != tuple(groups) or known.record_name != record_name:
            raise ValueError(f"layout {name!r} is composed already, of other groups")
        return known
    by_name = {g.name: g for g in groups}
    order = schema_order or tuple(by_name)
    if sorted(order) != sorted(by_name):
        raise ValueError(f"layout {name!r}: schema_order {order} is not {tuple(by_name)}")
    schema = tuple(c for n in order for c in by_name[n].columns)
    layout = Layout(name, tuple(groups), record_name, doc, schema)
    if any(k.header == layout.header for k in _KNOWN.values()):
        raise ValueError(f"layout {name!r} has the header of another layout")
    _KNOWN[name] = layout
    return layout


def known_layouts() -> tuple[Layout, ...]:
    """Every layout composed so far: the gauge's, and each task's whose module is imported
    (`quadprobe.tasks` imports them all)."""
    return tuple(_KNOWN.values())


def layout_of(record: RecordBase) -> Layout:
    """Return the layout a record is written in."""
    return next(lay for lay in _KNOWN.values() if lay.record_name == type(record).__name__
                and type(record) is lay.record)  # fmt: skip


_STEREO_DOC = (
    "One completed trial of a stereo session: `TrialRecord` and each eye's image of the probe."
    """

Images are on each eye's screen (image pixels, x right, y down; `quadprobe.stimuli.stereo`);
disparities are right minus left: a positive horizontal one is uncrossed (behind the screen).
"""
)


def _gauge(stereo: bool, motion: bool, shadow: bool) -> Layout:
    """The gauge's layout with these groups; its record type keeps the name and description
    its class had before the groups, its schema the order of that class's fields (mixins
    first: shadow, motion; stereo, a subclass, last)."""
    if stereo and not (motion or shadow):
        doc = _STEREO_DOC
    elif not (stereo or motion or shadow):
        doc = "One completed trial: a row of the session CSV (fields in column order)."
    else:
        doc = ("One completed trial of a " + ("stereo " if stereo else "") + "session"
               + (" with moving scenes" if motion else "")
               + ((" that cast shadows" if motion else " whose scenes cast shadows")
                  if shadow else "") + ".")  # fmt: skip
    parts = [p for p, on in (("stereo", stereo), ("motion", motion), ("shadow", shadow)) if on]
    order = tuple(n for n, on in (("shadow", shadow), ("motion", motion)) if on)
    order += ("base", "probe", "gauge", "timing", "stamp") + (("stereo",) if stereo else ())
    return compose("-".join(parts) or "monocular", GAUGE, stereo=stereo, motion=motion,
                   shadow=shadow, schema_order=order, doc=doc,
                   record_name="".join(p.title() for p in parts) + "TrialRecord")  # fmt: skip


MONOCULAR = _gauge(False, False, False)
STEREO = _gauge(True, False, False)
MOTION = _gauge(False, True, False)
STEREO_MOTION = _gauge(True, True, False)
SHADOW = _gauge(False, False, True)
STEREO_SHADOW = _gauge(True, False, True)
MOTION_SHADOW = _gauge(False, True, True)
STEREO_MOTION_SHADOW = _gauge(True, True, True)
#: The gauge's layouts.
GAUGE_LAYOUTS = (MONOCULAR, STEREO, MOTION, STEREO_MOTION, SHADOW, STEREO_SHADOW, MOTION_SHADOW,
                 STEREO_MOTION_SHADOW)  # fmt: skip
COLUMNS = MONOCULAR.columns
HEADER = MONOCULAR.header
#: The gauge's record types by name, composed on first use (`Layout.record`).
_RECORDS = {"TrialRecord": MONOCULAR, "StereoTrialRecord": STEREO,
            "MotionTrialRecord": MOTION, "StereoMotionTrialRecord": STEREO_MOTION}  # fmt: skip


def __getattr__(name: str) -> Any:
    if name in _RECORDS:
        return _RECORDS[name].record
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def layout_for(*, stereo: bool, motion: bool, shadows: bool = False) -> Layout:
    """Return the layout of a gauge session: stereo columns for a stereo display, motion
    columns when any scene moves, shadow columns when any scene casts shadows."""
    return _gauge(stereo, motion, shadows)


Category = Literal["cup", "rut", "saddle", "ridge", "cap"]
