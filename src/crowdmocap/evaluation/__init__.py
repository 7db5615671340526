"""The paper's evaluations (section 4) and labeling scores.

* :func:`score_labeling`: right-participant and right-name shares, ghosts taken,
  identity switches and IDF1 of a labeling against the truth;
* :func:`run_robustness_grid`: robustness of the position estimation to marker loss
  (section 4.1, Fig. 6) and :func:`expected_error`, its lookup;
* :func:`run_overall_evaluation`: a good trial degraded to a bad one's loss, both
  reconstructed and compared in ``theta`` and ``r`` (section 4.2).

The command-line entry points are in :mod:`crowdmocap.evaluation.commands`.
"""

from crowdmocap.evaluation.labeling_score import score_labeling
from crowdmocap.evaluation.overall import (
    PAPER_OVERALL,
    compare_theta_r,
    degrade_capture,
    degrade_visibility,
    run_overall_evaluation,
)
from crowdmocap.evaluation.robustness import (
    RobustnessOptions,
    RobustnessTable,
    expected_error,
    read_robustness_csv,
    run_robustness_grid,
)

__all__ = [
    "PAPER_OVERALL",
    "RobustnessOptions",
    "RobustnessTable",
    "compare_theta_r",
    "degrade_capture",
    "degrade_visibility",
    "expected_error",
    "read_robustness_csv",
    "run_overall_evaluation",
    "run_robustness_grid",
    "score_labeling",
]
