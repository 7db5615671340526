"""Position estimation (paper section 3.3): skeleton, orientation, fit, gap filling.

Public API: :func:`estimate_trajectories`, :func:`estimate_trajectories_with_report`,
:func:`estimate_skeleton`, :class:`EstimationOptions`, :class:`EstimationReport`.
"""

from crowdmocap.reconstruction.estimate import (
    METHODS,
    EstimationReport,
    ParticipantReport,
    estimate_trajectories,
    estimate_trajectories_with_report,
)
from crowdmocap.reconstruction.options import EstimationOptions
from crowdmocap.reconstruction.orientation import estimate_orientation
from crowdmocap.reconstruction.skeleton import Skeleton, estimate_skeleton

__all__ = [
    "METHODS",
    "EstimationOptions",
    "EstimationReport",
    "ParticipantReport",
    "Skeleton",
    "estimate_orientation",
    "estimate_skeleton",
    "estimate_trajectories",
    "estimate_trajectories_with_report",
]
