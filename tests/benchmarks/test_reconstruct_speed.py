"""Time and peak memory of ``reconstruct`` against the floor of reading its file.

For each simulated trial: every stage (in process), the whole
``crowdmocap reconstruct --no-report`` command, and beside them, in the same run,
streaming the file with the ``c3d`` package (alternated with the command) and
``numpy.fromfile``. Then the scaling series: time linear in valid samples.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from bench_support import (
    MAX_SCALING_EXPONENT,
    SPECS,
    Results,
    TrialSpec,
    check_targets,
    measure_trial,
    scaling,
    trial_path,
)


@pytest.mark.parametrize("spec", SPECS, ids=[s.name for s in SPECS])
def test_trial(
    spec: TrialSpec, benchmark: Any, results: Results, work: Path, pipeline_ready: None
) -> None:
    path = trial_path(spec)
    result = measure_trial(spec, path, work, benchmark)
    problems = check_targets(spec, result)
    results.trials[spec.name] = result
    results.save()
    assert not problems, f"{spec.name}: " + "; ".join(problems)


def test_scaling_is_linear_in_valid_samples(results: Results, pipeline_ready: None) -> None:
    series = [s for s in SPECS if s.series]
    measured = [s.name for s in series if s.name in results.trials]
    if len(measured) < 2:
        pytest.skip("fewer than two trials of the scaling series were measured in this run")
    found = scaling(results.trials)
    results.scaling = found
    results.save()
    problems = []
    if found["pipeline_exponent"] > MAX_SCALING_EXPONENT:
        problems.append(f"pipeline time grows as samples^{found['pipeline_exponent']:.2f}")
    for stage, exponent in found["stage_exponents"].items():
        if exponent > MAX_SCALING_EXPONENT:
            problems.append(f"stage {stage} grows as samples^{exponent:.2f}")
    assert not problems, "; ".join(problems) + f" (target <= {MAX_SCALING_EXPONENT})"
