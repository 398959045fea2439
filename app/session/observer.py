"""The simulated observer: a perceived normal from the true one, with slant gain and noise.

The perceived normal keeps the true tilt (view convention), scales the true slant by
`slant_gain` (limited like the gauge), and is then perturbed by von Mises-Fisher noise whose
concentration is kappa = 1 / spread^2 (spread in radians): for small spreads the angle between
the noisy and the noise-free normal is then Rayleigh-distributed with scale `spread`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from quadprobe.session.gauge import DRAG_PX_PER_UNIT, MAX_SLANT_DEG, GaugeSetting
from quadprobe.session.machine import Drag, Event, FrameSpec, Key
from quadprobe.stimuli.orientation import normal_from_slant_tilt_view, slant_tilt_view


def sample_vmf(
    mean: NDArray[np.float64], kappa: float, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Return a unit vector from the von Mises-Fisher distribution on the sphere (3D).

    Exact inverse of the distribution of w = cos(angle): with u uniform, 1 - w =
    -log(u + (1 - u) exp(-2 kappa)) / kappa, computed without cancellation near w = 1.
    """
    mu = np.asarray(mean, dtype=np.float64)
    mu = mu / np.linalg.norm(mu)
    if math.isinf(kappa):
        return mu.copy()
    u = rng.uniform(0.0, 1.0)
    one_minus_w = -math.log(u + (1.0 - u) * math.exp(-2.0 * kappa)) / kappa
    one_minus_w = min(max(one_minus_w, 0.0), 2.0)
    w = 1.0 - one_minus_w
    sin_angle = math.sqrt(one_minus_w * (2.0 - one_minus_w))
    helper = np.array([1.0, 0.0, 0.0]) if abs(mu[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    a = np.cross(mu, helper)
    a /= np.linalg.norm(a)
    b = np.cross(mu, a)
    phi = rng.uniform(0.0, 2.0 * math.pi)
    out: NDArray[np.float64] = w * mu + sin_angle * (math.cos(phi) * a + math.sin(phi) * b)
    return out


def kappa_for_spread(spread_deg: float) -> float:
    """Return the vMF concentration of an angular spread (degrees); infinite for no noise."""
    if spread_deg < 0:
        raise ValueError("the noise spread must be >= 0 degrees")
    return math.inf if spread_deg == 0 else 1.0 / math.radians(spread_deg) ** 2


def expected_mean_angle_deg(spread_deg: float) -> float:
    """Return E[angle] (degrees) under vMF noise of a spread, by numerical integration.

    The angle theta has density kappa sin(theta) exp(kappa (cos theta - 1)) / (1 - exp(-2 kappa)).
    """
    kappa = kappa_for_spread(spread_deg)
    if math.isinf(kappa):
        return 0.0
    theta = np.linspace(0.0, math.pi, 200001)
    dens = (
        kappa
        * np.sin(theta)
        * np.exp(kappa * (np.cos(theta) - 1.0))
        / (1.0 - math.exp(-2.0 * kappa))
    )
    return math.degrees(float(np.trapezoid(theta * dens, theta)))


class SimulatedObserver:
    """Perceives normals with a slant gain and vMF noise, reproducibly from a seed."""

    def __init__(self, *, noise_deg: float = 0.0, slant_gain: float = 1.0, seed: int = 0) -> None:
        if slant_gain <= 0 or not math.isfinite(slant_gain):
            raise ValueError("the slant gain must be a positive number")
        self.kappa = kappa_for_spread(noise_deg)
        self.slant_gain = slant_gain
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def begin_trial(self, index: int) -> None:
        """Draw this trial's noise from the seed and the trial index alone (not from the trials
        before it), so that a resumed session answers each trial as an uninterrupted one."""
        self.rng = np.random.default_rng([self.seed, index])

    def perceive(self, normal: NDArray[np.float64], point: NDArray[np.float64]) -> GaugeSetting:
        """Return the gauge setting this observer would make for a true normal at a point
        (or, for an orthographic scene, along its line of sight: `ProbePoint.line_of_sight`)."""
        s, t = slant_tilt_view(normal, point)
        tilt = 0.0 if math.isnan(float(t)) else float(t)
        slant = min(float(s) * self.slant_gain, MAX_SLANT_DEG)
        seen = normal_from_slant_tilt_view(slant, tilt, point)
        noisy = sample_vmf(seen, self.kappa, self.rng)
        if (
            float(noisy @ point) > 0
        ):  # noise tipped it away from the eye: the gauge cannot show that
            noisy = seen
        return GaugeSetting.from_normal(noisy, point)


Truths = dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]


def truths_of(resolved: Iterable[Any]) -> Truths:
    """Return what an `ObserverDriver` needs of resolved probes: by probe id, the true visible
    normal and the line of sight through the point (the point itself in perspective)."""
    return {r.spec.id: (r.point.normal, r.point.line_of_sight) for r in resolved}


class ObserverDriver:
    """Turns a simulated observer into input events for a session window.

    Text screens get Space. When the gauge appears, the observer perceives the probe's true
    normal, drags the gauge straight to that setting, and confirms it on the next frame.
    """

    def __init__(
        self,
        observer: SimulatedObserver,
        truths: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
        *,
        pointer_scale: float | None = None,
    ) -> None:
        self.observer = observer
        self.truths = truths  # probe id -> (true visible normal, line of sight: `truths_of`)
        self._target: GaugeSetting | None = None
        #: an online participant's mouse: it moves in whole pixels of a screen drawn this many
        #: times the design's size, so a drag is a whole number of those over the scale (as the
        #: page reports it); None: the drag that reaches the setting exactly
        if pointer_scale is not None and not (math.isfinite(pointer_scale) and
                                              0.01 <= pointer_scale <= 100):  # fmt: skip
            raise ValueError(f"pointer scale {pointer_scale}: from 0.01 to 100")
        self.pointer_scale = pointer_scale

    def __call__(self, frame: FrameSpec) -> list[Event]:
        """Return the input this observer gives in answer to a frame."""
        if frame.phase == "text":
            return [Key("space")]
        if frame.phase != "gauge" or frame.gauge_setting is None or frame.probe_id is None:
            self._target = None
            return []
        if self._target is None:
            normal, point = self.truths[frame.probe_id]
            if frame.trial_index is not None:
                self.observer.begin_trial(frame.trial_index)
            self._target = self.observer.perceive(normal, point)
            qx, qy = frame.gauge_setting.disc
            tx, ty = self._target.disc
            dx, dy = (tx - qx) * DRAG_PX_PER_UNIT, -(ty - qy) * DRAG_PX_PER_UNIT
            if self.pointer_scale is not None:
                s = self.pointer_scale
                dx, dy = round(dx * s) / s, round(dy * s) / s
            return [Drag(dx, dy)]
        self._target = None
        return [Key("space")]


class TaskObserver:
    """Answers the tasks other than the gauge from the engine's truth, with Gaussian noise.

    depth_pairs: each point's depth is perceived with independent noise of sd
    `depth_noise_px` (Thurstone's case V: the difference has sd sqrt(2) times that), and the
    nearer perceived point is chosen. shape_index: the shape index is perceived with noise of
    sd `shape_noise` (clipped to [-1, 1]) and its category chosen. An exact tie is a coin toss.
    """

    def __init__(
        self,
        *,
        depth_noise_px: float = 0.0,
        shape_noise: float = 0.0,
        slant_jnd_deg: float = 0.0,
        lapse: float = 0.0,
        seed: int = 0,
    ) -> None:
        for name, v in (("the depth noise", depth_noise_px), ("the shape noise", shape_noise),
                        ("the slant JND", slant_jnd_deg)):  # fmt: skip
            if not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a number >= 0")
        if not 0.0 <= lapse <= 1.0:
            raise ValueError("the lapse rate must be from 0 to 1")
        self.depth_noise_px = depth_noise_px
        self.shape_noise = shape_noise
        self.slant_jnd_deg = slant_jnd_deg
        self.lapse = lapse
        self.seed = seed
        self.rng = np.random.default_rng(seed)

    def begin_trial(self, index: int) -> None:
        """Draw this trial's noise from the seed and the trial index alone (`SimulatedObserver`)."""
        self.rng = np.random.default_rng([self.seed, index])

    def more_slanted(self, first_deg: float, second_deg: float) -> int:
        """Return 1 or 2: the interval whose patch this observer sees as more slanted. Each
        slant is perceived with Gaussian noise of sd JND / (sqrt(2) Phi^-1(0.75)), so that a
        difference of one JND is chosen right 75 % of the time; with probability `lapse` the
        answer is a coin toss."""
        from quadprobe.psychometric import JND_PER_SIGMA

        if self.lapse > 0 and self.rng.uniform() < self.lapse:
            return 1 if self.rng.uniform() < 0.5 else 2
        sd = self.slant_jnd_deg / (math.sqrt(2.0) * JND_PER_SIGMA)
        a = first_deg + (self.rng.normal(0.0, sd) if sd > 0 else 0.0)
        b = second_deg + (self.rng.normal(0.0, sd) if sd > 0 else 0.0)
        if a == b:
            return 1 if self.rng.uniform() < 0.5 else 2
        return 1 if a > b else 2

    def closer(self, z_a: float, z_b: float) -> str:
        """Return "a" or "b": the point this observer sees as closer (smaller depth)."""
        sd = self.depth_noise_px
        za = z_a + (self.rng.normal(0.0, sd) if sd > 0 else 0.0)
        zb = z_b + (self.rng.normal(0.0, sd) if sd > 0 else 0.0)
        if za == zb:
            return "a" if self.rng.uniform() < 0.5 else "b"
        return "a" if za < zb else "b"

    def category(self, shape_index: float) -> str:
        """Return the shape category this observer sees for a true shape index."""
        from quadprobe.stimuli.curvature import category_of

        s = shape_index + (self.rng.normal(0.0, self.shape_noise) if self.shape_noise > 0 else 0.0)
        return category_of(min(1.0, max(-1.0, s)))


class TaskDriver:
    """Turns a `TaskObserver` into key presses: Space on text screens, and on a response
    screen's first frame the answer's key: the first key of `keys` (the task's, answer by key)
    that gives it (`quadprobe.tasks`)."""

    def __init__(self, observer: TaskObserver, truths: dict[str, tuple[float, float]],
                 keys: dict[str, Any]) -> None:  # fmt: skip
        self.observer = observer
        self.truths = truths  # probe id -> (depth z px, shape index): `task_truths`
        self.keys = keys
        self._answered: FrameSpec | None = None  # the response screen answered last

    def _key(self, answer: object) -> Key:
        return Key(next(k for k, v in self.keys.items() if v == answer))

    def __call__(self, frame: FrameSpec) -> list[Event]:
        if frame.phase == "text":
            return [Key("space")]
        if frame.phase != "response" or frame.probe_id is None or frame is self._answered:
            return []
        self._answered = frame  # one answer a screen (a trial's screen is one object)
        if frame.trial_index is not None:
            self.observer.begin_trial(frame.trial_index)
        if frame.slants_deg is not None:
            return [self._key(self.observer.more_slanted(*frame.slants_deg))]
        if frame.second_probe_id is not None:
            choice = self.observer.closer(self.truths[frame.probe_id][0],
                                          self.truths[frame.second_probe_id][0])  # fmt: skip
            return [self._key(choice)]
        return [self._key(self.observer.category(self.truths[frame.probe_id][1]))]


def task_truths(exp: Any, resolved: Iterable[Any]) -> dict[str, tuple[float, float]]:
    """Return what a `TaskDriver` needs of resolved probes: by id, (depth z, shape index)."""
    from quadprobe.stimuli.curvature import shape_at

    def shape_index(r: Any) -> float:
        q = exp.scenes[r.spec.scene].surfaces[r.point.surface].quadric
        return shape_at(q, r.point.point, r.point.normal).shape_index

    return {r.spec.id: (float(r.point.point[2]), float(shape_index(r))) for r in resolved}
