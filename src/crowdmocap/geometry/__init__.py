"""Floor alignment and lane coordinates (paper section 3.1)."""

from crowdmocap.geometry.align import align_capture, align_capture_details
from crowdmocap.geometry.coordinates import to_cylindrical_coordinates, to_lane_coordinates
from crowdmocap.geometry.floor import FloorFit, fit_floor, fit_floor_details
from crowdmocap.geometry.lane import Alignment, CircleLane, Lane, OvalLane, lane_from_dict
from crowdmocap.geometry.lane_fit import LaneFit, fit_lane, fit_lane_details
from crowdmocap.geometry.options import LaneOptions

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
