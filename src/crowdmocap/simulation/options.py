"""Options of a simulated crowd capture (:class:`SceneOptions`)."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Final

from crowdmocap.errors import ConfigError

__all__ = ["LANES", "LOSS_MODELS", "SceneOptions"]

LANES: Final = ("circle", "oval")
BODY_HEADINGS: Final = ("lane", "walk")
LOSS_MODELS: Final = ("cameras", "markov")


def _positive(name: str, value: float, *, allow_zero: bool = False) -> None:
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"Expected {name} {bound}, but got {value!r}.")


@dataclass(frozen=True, kw_only=True)
class SceneOptions:
    """Every parameter of a simulated crowd capture.

    Lengths in metres, durations in seconds, rates in hertz, angles in degrees.

    Parameters
    ----------
    lane
        ``"circle"`` (a ring) or ``"oval"`` (two straights along x joined by half circles).
    radius_m
        Radius of the circle lane's centre line.
    straight_length_m, end_radius_m
        Oval lane: length of each straight and radius of the ends (the Jülich CroMa oval
        is 2.3 m and 1.65 m).
    lane_width_m
        Width between the inner and outer walls. The walking model is single file;
        a wider lane only lets people spread across it.
    overtaking
        Two files side by side, the outer one faster, so that people pass each other
        (needs ``lane_width_m >= 1.2``); otherwise everyone walks single file.
    inner_wall_height_m, outer_wall_height_m
        Height of the walls; both occlude the cameras' view.
    n_participants
        Number of people (ignored with ``from_trajectories``: the file decides).
    duration_s
        Duration of the trial (with ``from_trajectories``: at most this long).
    frame_rate
        Capture frame rate.
    direction
        +1 walks counter-clockwise seen from above, -1 clockwise.
    body_heading, heading_smooth_s
        Where the torsos face: ``"lane"`` along the lane, ``"walk"`` along each
        person's own walking direction (their sideways drift turns them), averaged
        over ``heading_smooth_s``; replayed real walking drifts across the lane by
        about 19 degrees (sd over 0.5 s) on the CroMa oval files.
    n_cameras
        Cameras on a ring outside the outer wall (ignored when ``camera_positions``).
    camera_positions
        Explicit camera positions in the lane frame, each aimed at the lane centre.
    camera_height_m
        Height of the cameras on the ring.
    camera_distance_m
        Horizontal distance of the camera ring beyond the outer wall.
    camera_fov_deg
        Full opening angle of each camera's cone of view.
    camera_range_m
        Farthest distance at which a camera resolves a marker.
    min_cameras
        A marker is reconstructed when at least this many cameras see it.
    merge_angle_deg
        Two markers seen closer than this angle by a camera merge into one blob that
        the camera cannot use (0 disables).
    body_radius_m
        Mean radius of the occluding body cylinder (scaled by each person's size).
    noise_m
        Standard deviation of the measurement noise per coordinate.
    floor_tilt_deg
        Tilt of the input frame's floor; None draws 0.5-2 degrees.
    floor_rotation_deg
        Rotation about the vertical of the input frame; None draws it uniformly.
    floor_translation_m
        Position of the lane centre in the input frame; None draws it
        (x, y within 3 m, z within 0.2 m).
    short_ghost_rate_hz
        Short ghosts appearing per second (mean).
    short_ghost_mean_s
        Mean duration of a short ghost (exponential, at least one frame).
    n_static_ghosts
        Long static reflections; about half of them at marker height inside the lane.
    reuse_points
        When true, a new fragment takes the lowest free point index instead of a new point.
    jump_fragments
        When true, a point may continue on another marker that passes within
        ``jump_distance_m`` (with probability ``jump_probability`` per close pass).
    jump_distance_m, jump_probability
        See ``jump_fragments``.
    loss_model
        ``"cameras"`` (occlusion by bodies and walls) or ``"markov"`` (the paper's
        two-state Markov model on otherwise fully visible markers).
    markov_a, markov_tau_s
        Markov model: share of time lost and mean duration of a loss.
    flicker_a, flicker_tau_s
        Extra random short losses on top of the camera model (a Markov model).
    dropout_rate_hz, dropout_max_s
        Whole-person dropouts (all four markers lost) per person per second, with
        durations uniform up to ``dropout_max_s``.
    labeled
        Write labeled points ``P01:H`` (one point per participant marker) instead of
        unlabeled ``*k`` points; ghosts stay unlabeled.
    from_trajectories
        PeTrack text (``id frame x y z`` in metres) to drive the walk instead of the
        walking model; resampled to ``frame_rate`` and mapped onto the scene's lane.
    trajectories_frame_rate
        Frame rate of ``from_trajectories`` when its header does not say.
    trajectories_start_s
        Start this many seconds into the span where everyone in ``from_trajectories``
        is present (0: at its beginning, often a standing start; later starts give the
        jams of a trial under way).
    walk_rate_hz
        Step rate of the walking model (interpolated smoothly to ``frame_rate``).
    desired_speed_mps, desired_speed_sd_mps
        Mean and spread of the free walking speed.
    time_gap_s
        Mean time gap of the following model (speed = (gap - min_spacing) / time_gap).
    min_spacing_m
        Mean distance between consecutive people at standstill.
    relaxation_s
        Reaction (relaxation) time of the speed.
    speed_noise_mps
        Standard deviation of the speed noise (drives stop-and-go at high density).
    """

    lane: str = "circle"
    radius_m: float = 2.0
    straight_length_m: float = 2.3
    end_radius_m: float = 1.65
    lane_width_m: float = 0.8
    overtaking: bool = False
    inner_wall_height_m: float = 1.0
    outer_wall_height_m: float = 1.0
    n_participants: int = 16
    duration_s: float = 30.0
    frame_rate: float = 120.0
    direction: int = 1
    body_heading: str = "lane"
    heading_smooth_s: float = 0.5
    n_cameras: int = 12
    camera_positions: tuple[tuple[float, float, float], ...] | None = None
    camera_height_m: float = 3.0
    camera_distance_m: float = 1.0
    camera_fov_deg: float = 60.0
    camera_range_m: float = 5.0
    min_cameras: int = 2
    merge_angle_deg: float = 4.5
    body_radius_m: float = 0.2
    noise_m: float = 0.001
    floor_tilt_deg: float | None = None
    floor_rotation_deg: float | None = None
    floor_translation_m: tuple[float, float, float] | None = None
    short_ghost_rate_hz: float = 1.0
    short_ghost_mean_s: float = 0.15
    n_static_ghosts: int = 3
    reuse_points: bool = False
    jump_fragments: bool = False
    jump_distance_m: float = 0.06
    jump_probability: float = 0.5
    loss_model: str = "cameras"
    markov_a: float = 0.3
    markov_tau_s: float = 0.5
    flicker_a: float = 0.01
    flicker_tau_s: float = 0.03
    dropout_rate_hz: float = 0.0
    dropout_max_s: float = 2.5
    labeled: bool = False
    from_trajectories: str | None = None
    trajectories_frame_rate: float = 25.0
    trajectories_start_s: float = 0.0
    walk_rate_hz: float = 20.0
    desired_speed_mps: float = 1.2
    desired_speed_sd_mps: float = 0.15
    time_gap_s: float = 1.0
    min_spacing_m: float = 0.36
    relaxation_s: float = 0.6
    speed_noise_mps: float = 0.05

    def __post_init__(self) -> None:
        if self.lane not in LANES:
            raise ConfigError(
                f"Expected lane to be one of {', '.join(LANES)}, but got {self.lane!r}."
            )
        if self.loss_model not in LOSS_MODELS:
            raise ConfigError(
                f"Expected loss_model to be one of {', '.join(LOSS_MODELS)}, "
                f"but got {self.loss_model!r}."
            )
        if self.body_heading not in BODY_HEADINGS:
            raise ConfigError(
                f"Expected body_heading to be one of {', '.join(BODY_HEADINGS)}, "
                f"but got {self.body_heading!r}."
            )
        if self.direction not in (1, -1):
            raise ConfigError(
                f"Expected direction +1 (counter-clockwise) or -1 (clockwise), "
                f"but got {self.direction!r}."
            )
        for name in (
            "radius_m",
            "straight_length_m",
            "end_radius_m",
            "lane_width_m",
            "duration_s",
            "frame_rate",
            "camera_height_m",
            "camera_fov_deg",
            "camera_range_m",
            "body_radius_m",
            "short_ghost_mean_s",
            "jump_distance_m",
            "markov_tau_s",
            "flicker_tau_s",
            "dropout_max_s",
            "trajectories_frame_rate",
            "walk_rate_hz",
            "desired_speed_mps",
            "time_gap_s",
            "min_spacing_m",
            "relaxation_s",
            "heading_smooth_s",
        ):
            _positive(name, float(getattr(self, name)))
        for name in (
            "inner_wall_height_m",
            "outer_wall_height_m",
            "camera_distance_m",
            "merge_angle_deg",
            "noise_m",
            "short_ghost_rate_hz",
            "desired_speed_sd_mps",
            "speed_noise_mps",
            "dropout_rate_hz",
            "trajectories_start_s",
        ):
            _positive(name, float(getattr(self, name)), allow_zero=True)
        if self.lane_width_m >= 2 * (
            self.radius_m if self.lane == "circle" else self.end_radius_m
        ):
            raise ConfigError(
                f"Expected lane_width_m below the lane's diameter, but got {self.lane_width_m}."
            )
        if self.overtaking and self.lane_width_m < 1.2:
            raise ConfigError(
                f"Expected lane_width_m >= 1.2 with overtaking, but got {self.lane_width_m}.",
                hint="widen the lane so that two people fit side by side",
            )
        if self.n_participants < 1:
            raise ConfigError(f"Expected n_participants >= 1, but got {self.n_participants}.")
        length = self.lane_length_m
        if self.from_trajectories is None and self.n_participants * 0.3 > length:
            raise ConfigError(
                f"Expected at most {int(length / 0.3)} participants on a {length:.1f} m lane "
                f"(0.3 m each), but got {self.n_participants}.",
                hint="use fewer participants or a longer lane",
            )
        if self.camera_fov_deg >= 180:
            raise ConfigError(f"Expected camera_fov_deg < 180, but got {self.camera_fov_deg}.")
        if self.camera_positions is None:
            if self.n_cameras < 2:
                raise ConfigError(f"Expected n_cameras >= 2, but got {self.n_cameras}.")
        elif len(self.camera_positions) < 2 or any(len(p) != 3 for p in self.camera_positions):
            raise ConfigError(
                "Expected camera_positions to hold at least two (x, y, z) positions, "
                f"but got {self.camera_positions!r}."
            )
        if not 1 <= self.min_cameras <= self.camera_count:
            raise ConfigError(
                f"Expected 1 <= min_cameras <= {self.camera_count}, but got {self.min_cameras}."
            )
        if self.n_static_ghosts < 0:
            raise ConfigError(f"Expected n_static_ghosts >= 0, but got {self.n_static_ghosts}.")
        for name in ("markov_a", "flicker_a"):
            value = float(getattr(self, name))
            if not 0 <= value < 1:
                raise ConfigError(f"Expected 0 <= {name} < 1, but got {value}.")
        if not 0 <= self.jump_probability <= 1:
            raise ConfigError(
                f"Expected 0 <= jump_probability <= 1, but got {self.jump_probability}."
            )
        if self.floor_tilt_deg is not None and not 0 <= self.floor_tilt_deg < 45:
            raise ConfigError(f"Expected 0 <= floor_tilt_deg < 45, but got {self.floor_tilt_deg}.")
        if self.floor_translation_m is not None and len(self.floor_translation_m) != 3:
            raise ConfigError(
                f"Expected floor_translation_m (x, y, z), but got {self.floor_translation_m!r}."
            )

    @property
    def lane_length_m(self) -> float:
        """Length of the lane's centre line."""
        if self.lane == "circle":
            return 2 * math.pi * self.radius_m
        return 2 * self.straight_length_m + 2 * math.pi * self.end_radius_m

    @property
    def camera_count(self) -> int:
        """Number of cameras."""
        return self.n_cameras if self.camera_positions is None else len(self.camera_positions)

    def to_dict(self) -> dict[str, object]:
        """Return a JSON-ready dictionary of every option."""
        out = asdict(self)
        if self.camera_positions is not None:
            out["camera_positions"] = [list(p) for p in self.camera_positions]
        if self.floor_translation_m is not None:
            out["floor_translation_m"] = list(self.floor_translation_m)
        return out
