"""Floor alignment and lane coordinates (paper section 3.1)."""

from crowdmocap.geometry.lane import Alignment, CircleLane, Lane

__all__ = ["Alignment", "CircleLane", "Lane"]
