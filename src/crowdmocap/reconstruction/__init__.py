"""Position estimation (paper section 3.3): skeleton, orientation, fit, gap filling.

Public API: :func:`estimate_trajectories`, :func:`estimate_trajectories_with_report`,
:func:`estimate_skeleton`, :class:`EstimationOptions`, :class:`EstimationReport`.
Names are imported on first use, so that ``crowdmocap.reconstruction.options`` stays
cheap.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from crowdmocap._lazy import lazy_exports

if TYPE_CHECKING:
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

_EXPORTS = {
    "METHODS": ".estimate",
    "EstimationReport": ".estimate",
    "ParticipantReport": ".estimate",
    "estimate_trajectories": ".estimate",
    "estimate_trajectories_with_report": ".estimate",
    "EstimationOptions": ".options",
    "estimate_orientation": ".orientation",
    "Skeleton": ".skeleton",
    "estimate_skeleton": ".skeleton",
}
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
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
