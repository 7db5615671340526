"""Fixtures of the opt-in benchmark (``make bench``; not collected by ``make test``)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from bench_support import QUICK, REPO, Results, missing_pipeline, results_path


@pytest.fixture(scope="session")
def pipeline_ready() -> None:
    """Skip the benchmark while the pipeline cannot run end to end."""
    missing = missing_pipeline()
    if missing:
        pytest.skip(f"the pipeline does not run end to end yet: {missing}")


@pytest.fixture(scope="session")
def results() -> Iterator[Results]:
    """This session's measurements; saved to JSON, and the docs' table refreshed."""
    store = Results(results_path())
    yield store
    if store.trials:
        store.save()
        if os.environ.get("CROWDMOCAP_BENCH_DOCS", "0" if QUICK else "1") != "0":
            _refresh_docs(store.path)


def _refresh_docs(json_path: Path) -> None:
    import importlib.util

    script = REPO / "scripts" / "bench_table.py"
    spec = importlib.util.spec_from_file_location("bench_table", script)
    if spec is None or spec.loader is None:
        return
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.update_docs(json_path, REPO / "docs" / "performance.md")


@pytest.fixture
def work(tmp_path: Path) -> Path:
    """A scratch folder for the outputs of one trial."""
    return tmp_path
