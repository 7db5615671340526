"""Options of the position estimation."""

from __future__ import annotations

from dataclasses import dataclass

from crowdmocap.errors import ConfigError

_ORIENTATIONS = ("lane", "velocity")
_SKELETONS = ("paper", "pairs")


@dataclass(frozen=True, kw_only=True)
class EstimationOptions:
    """Parameters of the position estimation (paper section 3.3 and 4.1).

    The first five fields are the paper's (section 4.1 values); the others tune the
    project's default method and the safety limits of both methods.

    Parameters
    ----------
    t0_s
        Initial window duration and increment of the adaptive window (paper 0.1 s).
    n_coefficients
        ``(N1, N2, N3)``: polynomial coefficients in x, y and z (paper 2, 2, 1); each
        1 (constant) or 2 (linear).
    min_samples_factor
        The window grows until it holds ``factor * max(N_k)`` measurements (paper 10).
    long_gap_s
        Gaps longer than this use lane neighbours (paper 2 s). In the default method
        gaps longer than this are *candidates* for neighbours: the method is chosen by
        self-calibration on artificial gaps.
    orientation
        ``"lane"`` (direction of the lane, the paper) or ``"velocity"`` (direction of
        the horizontal velocity, the lane direction where the participant is slower
        than ``stop_speed``).
    skeleton
        ``"paper"`` (median over frames where all four markers are seen, in the body
        frame given by the markers) or ``"pairs"`` (median of every measured pair of
        markers in the orientation frame, combined by least squares: works when the
        four are never seen together). ``None`` chooses per method (paper: ``"paper"``,
        default: ``"pairs"``).
    smooth_s
        Default method: duration of the local linear fit applied to the per-frame
        estimates (0 to keep the raw combination); a few hundredths of a second
        remove measurement noise and leave the gait.
    short_gap_s
        Default method: gaps up to this long are labeled ``fit``, longer ones
        ``interpolated`` or ``neighbours``.
    velocity_window_s
        Default method: one-sided window of the velocity estimate at a gap boundary.
    level_window_s
        Default method: one-sided window of the across-lane and height levels at a
        gap boundary (about one stride, to average out the gait sway).
    relax_s
        Default method: time constant with which the boundary deviation from that
        level decays inside a gap.
    end_window_s
        Default method: window of the lane speed held before the first and after the
        last sample.
    max_speed
        Upper bound (m/s) of any speed used to extrapolate or interpolate.
    max_acceleration
        Default method: bound (m/s^2) of the mean acceleration across a gap; a gap's
        boundary velocity differs from its mean velocity by at most
        ``max_acceleration * duration / 2`` (guards against velocities fitted to a
        few noisy frames).
    stop_speed
        Below this speed (m/s) a participant is taken as standing (velocity
        orientation falls back to the lane direction).
    walk_turn_share
        Default method with ``"lane"`` orientation: the share of each walker's turn
        from the lane (their drift across it, from the velocity of their centre) that
        their torso follows. None measures it from the shoulders over the whole trial
        (:func:`~crowdmocap.reconstruction.orientation.walk_turned`; below 0.2 it
        is taken as 0, torsos facing along the lane); 0 turns it off; 1 has every
        torso face where its owner walks.
    walk_turn_filter
        Default method, with ``walk_turn_share`` measured (None) and found: the turn
        is then the linear filter of the walk's drifts, over several windows and
        delays, that best predicts the shoulders
        (:func:`~crowdmocap.reconstruction.orientation.walk_filtered`); False keeps
        the one measured share.
    shoulder_window_s
        Default method with ``"lane"`` orientation on an oval lane: the lane direction
        is turned by the heading measured from the shoulders (``L``, ``R``), averaged
        over this half-window in seconds (then three times it where the shoulders
        are seen too rarely); corrects an oval found with straights that do not
        follow the walked path. 0 turns it off.
    place_window_m
        Default method with ``"lane"`` orientation on an oval lane: the lane direction
        is then turned by the heading error that everyone's shoulders show at the
        same place along the lane, averaged over this length in metres
        (:func:`~crowdmocap.reconstruction.orientation.place_corrected`); corrects
        where the participant's own shoulders are not seen. 0 turns it off.
    twist_threshold_deg
        Default method: where the markers seen fit the skeleton turned by more than
        this (degrees) from ``alpha`` for a moment (a torso twisted to look back or to
        start walking), the turn is added to ``alpha``, in full from twice this
        (:func:`~crowdmocap.reconstruction.twist.twist_corrected`). 0 turns it off.
    anchor_decay_s
        Default method: where only some markers are seen, their combination is
        corrected along the walking direction by its error measured where they are
        seen with others (:func:`~crowdmocap.reconstruction.marker_centres.anchor_centres`);
        the correction interpolated from the nearest such frames relaxes with this
        time constant (seconds) towards its local mean. 0 turns it off.
    anchor_baseline_s
        Default method: half-window (seconds) of that local mean.
    end_path_share
        Default method: before a participant's first sample and after its last, its
        place across the lane follows this share of the crowd's swing across the lane
        between where it was last seen and where its end takes it
        (:func:`~crowdmocap.reconstruction.crowd_path.bend_ends`). 0 holds its own level.
    calibrate
        Default method: choose between lane interpolation and neighbours by hiding
        artificial gaps of well-measured stretches (self-calibration). False: lane
        interpolation and held lane speed everywhere (the neighbours only for a
        participant seen too briefly to measure a speed).
    max_window_s
        Paper method: longest adaptive window before a frame is left to the
        neighbours or the end extrapolation.
    outlier_tolerance
        Default method: largest mean distance (m) between the centre a run of one
        marker implies and the one the participant's other markers imply; a run
        further away is re-read as the marker that fits (N/R or L/R swaps) or
        dropped (:mod:`.outliers`). 0 turns the check off.
    outlier_overlap_s
        Default method: time two runs must be seen together to be compared.
    track_window_s
        Default method: window of the local track that every marker is checked
        against (with ``outlier_tolerance > 0``).
    track_tolerance
        Default method: largest distance (m) of a marker's implied centre from that
        track; further ones are dropped.
    """

    t0_s: float = 0.1
    n_coefficients: tuple[int, int, int] = (2, 2, 1)
    min_samples_factor: int = 10
    long_gap_s: float = 2.0
    orientation: str = "lane"
    skeleton: str | None = None
    smooth_s: float = 0.04
    short_gap_s: float = 0.25
    velocity_window_s: float = 0.6
    level_window_s: float = 0.55
    relax_s: float = 0.15
    end_window_s: float = 1.0
    max_speed: float = 2.5
    max_acceleration: float = 0.5
    stop_speed: float = 0.1
    walk_turn_share: float | None = None
    walk_turn_filter: bool = True
    shoulder_window_s: float = 2.0
    place_window_m: float = 1.75
    twist_threshold_deg: float = 12.0
    anchor_decay_s: float = 1.0
    anchor_baseline_s: float = 2.0
    end_path_share: float = 0.5
    calibrate: bool = True
    max_window_s: float = 4.5
    outlier_tolerance: float = 0.05
    outlier_overlap_s: float = 0.03
    track_window_s: float = 0.5
    track_tolerance: float = 0.1

    def __post_init__(self) -> None:
        if self.orientation not in _ORIENTATIONS:
            raise ConfigError(
                f"Expected orientation in {_ORIENTATIONS}, but got {self.orientation!r}.",
                hint="use 'lane' for ring or oval trials, 'velocity' for free walking",
            )
        if self.skeleton is not None and self.skeleton not in _SKELETONS:
            raise ConfigError(
                f"Expected skeleton in {_SKELETONS} or None, but got {self.skeleton!r}."
            )
        if len(self.n_coefficients) != 3 or any(n not in (1, 2) for n in self.n_coefficients):
            raise ConfigError(
                f"Expected n_coefficients of three values 1 or 2, but got {self.n_coefficients}.",
                hint="the vectorised fit solves constant or linear polynomials (paper 2, 2, 1)",
            )
        positive = {
            "t0_s": self.t0_s,
            "long_gap_s": self.long_gap_s,
            "short_gap_s": self.short_gap_s,
            "velocity_window_s": self.velocity_window_s,
            "level_window_s": self.level_window_s,
            "relax_s": self.relax_s,
            "end_window_s": self.end_window_s,
            "max_speed": self.max_speed,
            "max_acceleration": self.max_acceleration,
            "max_window_s": self.max_window_s,
            "track_window_s": self.track_window_s,
            "track_tolerance": self.track_tolerance,
        }
        for name, value in positive.items():
            if not value > 0:
                raise ConfigError(f"Expected {name} > 0, but got {value!r}.")
        if not (self.outlier_tolerance >= 0 and self.outlier_overlap_s >= 0):
            raise ConfigError(
                "Expected outlier_tolerance >= 0 and outlier_overlap_s >= 0, but got "
                f"{self.outlier_tolerance!r} and {self.outlier_overlap_s!r}.",
                hint="use 0 to turn the marker check off",
            )
        if not self.smooth_s >= 0:
            raise ConfigError(f"Expected smooth_s >= 0, but got {self.smooth_s!r}.")
        if self.walk_turn_share is not None and not 0 <= self.walk_turn_share <= 1:
            raise ConfigError(
                f"Expected walk_turn_share None or in 0..1, but got {self.walk_turn_share!r}.",
                hint="leave it unset to measure it from the shoulders, 0 to turn it off",
            )
        if not self.shoulder_window_s >= 0:
            raise ConfigError(
                f"Expected shoulder_window_s >= 0, but got {self.shoulder_window_s!r}.",
                hint="use 0 to keep the plain lane direction",
            )
        if not self.place_window_m >= 0:
            raise ConfigError(
                f"Expected place_window_m >= 0, but got {self.place_window_m!r}.",
                hint="use 0 to keep the lane direction as the shoulders of each correct it",
            )
        if not 0 <= self.twist_threshold_deg < float("inf"):
            raise ConfigError(
                "Expected twist_threshold_deg >= 0 and finite, but got "
                f"{self.twist_threshold_deg!r}.",
                hint="use 0 to keep the orientation the lane and the shoulders give",
            )
        if not self.anchor_decay_s >= 0:
            raise ConfigError(
                f"Expected anchor_decay_s >= 0, but got {self.anchor_decay_s!r}.",
                hint="use 0 to keep the plain combination of the markers seen",
            )
        if not self.anchor_baseline_s > 0:
            raise ConfigError(
                f"Expected anchor_baseline_s > 0, but got {self.anchor_baseline_s!r}."
            )
        if not 0 <= self.end_path_share <= 1:
            raise ConfigError(
                f"Expected 0 <= end_path_share <= 1, but got {self.end_path_share!r}.",
                hint="use 0 to hold each participant's own level across the lane at the ends",
            )
        if self.min_samples_factor < 1:
            raise ConfigError(
                f"Expected min_samples_factor >= 1, but got {self.min_samples_factor}."
            )
