"""Analyses of reconstructed trajectories: single-file measures along the lane."""

from crowdmocap.analysis.analysis_csv import ANALYSIS_COLUMNS, write_analysis_csv
from crowdmocap.analysis.single_file import single_file_measures, walking_direction

__all__ = [
    "ANALYSIS_COLUMNS",
    "single_file_measures",
    "walking_direction",
    "write_analysis_csv",
]
