"""Floor alignment and lane coordinates (paper section 3.1).

Names are imported on first use, so that ``crowdmocap.geometry.options`` stays cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crowdmocap._lazy import lazy_exports

if TYPE_CHECKING:
    from crowdmocap.geometry.align import align_capture, align_capture_details
    from crowdmocap.geometry.coordinates import (
        to_cylindrical_coordinates,
        to_lane_coordinates,
    )
    from crowdmocap.geometry.floor import FloorFit, fit_floor, fit_floor_details
    from crowdmocap.geometry.lane import Alignment, CircleLane, Lane, OvalLane, lane_from_dict
    from crowdmocap.geometry.lane_fit import LaneFit, fit_lane, fit_lane_details
    from crowdmocap.geometry.options import LaneOptions

_EXPORTS = {
    "Alignment": ".lane",
    "CircleLane": ".lane",
    "Lane": ".lane",
    "OvalLane": ".lane",
    "lane_from_dict": ".lane",
    "FloorFit": ".floor",
    "fit_floor": ".floor",
    "fit_floor_details": ".floor",
    "LaneFit": ".lane_fit",
    "fit_lane": ".lane_fit",
    "fit_lane_details": ".lane_fit",
    "LaneOptions": ".options",
    "align_capture": ".align",
    "align_capture_details": ".align",
    "to_cylindrical_coordinates": ".coordinates",
    "to_lane_coordinates": ".coordinates",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = [
    "Alignment",
    "CircleLane",
    "FloorFit",
    "Lane",
    "LaneFit",
    "LaneOptions",
    "OvalLane",
    "align_capture",
    "align_capture_details",
    "fit_floor",
    "fit_floor_details",
    "fit_lane",
    "fit_lane_details",
    "lane_from_dict",
    "to_cylindrical_coordinates",
    "to_lane_coordinates",
]
