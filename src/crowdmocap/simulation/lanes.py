"""Lane shapes of the simulated scenes.

The circle is :class:`crowdmocap.geometry.CircleLane`, the oval
:class:`crowdmocap.geometry.OvalLane`: two straights along the x axis at
``y = +-radius`` joined by half circles centred on ``(+-straight_length / 2, 0)``,
``s = 0`` at the rightmost point and ``s`` growing counter-clockwise, ``d`` outwards.
"""

from __future__ import annotations

from crowdmocap.geometry.lane import CircleLane, Lane, OvalLane

__all__ = ["make_lane"]


def make_lane(kind: str, *, radius: float, straight_length: float, end_radius: float) -> Lane:
    """Return the true lane of a scene (the lane frame's centre line).

    Parameters
    ----------
    kind
        ``"circle"`` or ``"oval"``.
    radius
        Circle radius (m).
    straight_length, end_radius
        Oval straights and end radius (m).
    """
    if kind == "circle":
        return CircleLane(radius)
    return OvalLane(straight_length=straight_length, radius=end_radius)
