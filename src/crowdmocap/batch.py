"""Reconstruct many trials into one output tree: ``crowdmocap batch``.

Each input gets its own folder in the output tree, named after the input's stem (a
clash between two inputs of the same stem gets ``-2``, ``-3``... in the order of the
sorted input paths). ``batch.csv`` lists ``input,status,seconds,message`` (and the
trial's ``folder``), ``status`` in ``done``, ``skipped`` and ``failed``; it is rewritten
atomically after each finished trial, so an interrupted run leaves a valid file.

A finished trial folder holds a completion marker, :data:`MARKER_NAME`, written last:
the SHA-256 of the input file's content and of the configuration, and the files
written with their sizes. A rerun skips a trial whose marker matches the same input
content and configuration and whose files are all there; otherwise it redoes the trial,
replacing only the files a batch wrote. A folder that was not written by a batch run is
never touched: that trial is reported as failed.

Each trial is reconstructed into a hidden staging folder inside the output tree and
moved into place only when complete, so an interrupt or a failure leaves no partial
trial folder. Trials run one after the other, in ``workers`` processes
(:class:`concurrent.futures.ProcessPoolExecutor`), or on a Dask distributed cluster
(``scheduler``); the work is the same module-level function in all three cases.
"""

from __future__ import annotations

import contextlib
import csv
import glob
import hashlib
import io
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Final, Protocol

from crowdmocap import __version__, interrupts
from crowdmocap.config import Config
from crowdmocap.errors import ConfigError, CrowdMocapError, InputNotFoundError, OutputExistsError
from crowdmocap.staging import partial_folder

__all__ = [
    "BATCH_CSV",
    "BATCH_STATUSES",
    "MARKER_NAME",
    "BatchRow",
    "Runner",
    "config_sha256",
    "file_sha256",
    "reconstruct_trial",
    "resolve_inputs",
    "run_batch",
    "run_batch_command",
    "trial_folder_names",
    "write_batch_csv",
]

#: Name of the summary file in the output tree.
BATCH_CSV: Final = "batch.csv"
#: Columns of ``batch.csv`` (the contract's four, then the trial folder).
BATCH_COLUMNS: Final = ("input", "status", "seconds", "message", "folder")
#: Status of a trial in ``batch.csv``.
BATCH_STATUSES: Final = ("done", "skipped", "failed")
#: Completion marker written last into each finished trial folder.
MARKER_NAME: Final = ".crowdmocap-batch.json"
#: Identifies a marker written by this module.
_MARKER_TOOL: Final = "crowdmocap batch"
_MARKER_FORMAT: Final = 1
#: Suffixes taken from a folder given as an input.
_TRIAL_SUFFIXES: Final = (".c3d", ".csv")
_GLOB_CHARS: Final = frozenset("*?[")


class Runner(Protocol):
    """Reconstruct one trial into a folder that does not exist yet."""

    def __call__(self, input_path: Path, out: Path, *, config: Config, report: bool) -> Any:
        """Write the trial's outputs into ``out``; raise on failure."""


Info = Callable[[str], None]


@dataclass(frozen=True)
class BatchRow:
    """The outcome of one trial of a batch.

    Attributes
    ----------
    input
        The input path as given (after glob expansion).
    status
        ``"done"``, ``"skipped"`` or ``"failed"``.
    seconds
        Wall-clock time spent on the trial (checking, reconstructing, writing).
    message
        One line: empty when done, the reason when skipped or failed.
    folder
        The trial's output folder (empty when no folder was assigned).
    """

    input: str
    status: str
    seconds: float
    message: str = ""
    folder: str = ""


@dataclass(frozen=True)
class _Task:
    """Everything a worker needs to run one trial (picklable)."""

    input: str
    path: Path
    folder: Path
    config: Config
    config_sha256: str
    report: bool
    runner: Runner


def reconstruct_trial(input_path: Path, out: Path, *, config: Config, report: bool) -> Any:
    """Run :func:`crowdmocap.pipeline.reconstruct` on one trial (the default runner).

    Returns
    -------
    dict of str to float
        Seconds spent in each stage.
    """
    from crowdmocap.pipeline import reconstruct

    result = reconstruct(input_path, out, config=config, report=report)
    return dict(result.timings)


def file_sha256(path: str | Path) -> str:
    """Return the hexadecimal SHA-256 of a file's content (read in chunks)."""
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def config_sha256(config: Config) -> str:
    """Return the hexadecimal SHA-256 of a configuration's canonical JSON."""
    text = json.dumps(config.to_dict(), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def resolve_inputs(inputs: Iterable[str | Path]) -> tuple[list[str], list[str]]:
    """Expand files, folders and glob patterns into input files.

    A folder stands for its ``.c3d`` and ``.csv`` files (not recursive). The same file
    given twice is kept once.

    Parameters
    ----------
    inputs
        Paths of files or folders, or glob patterns (``trials/*.c3d``, ``**`` allowed).

    Returns
    -------
    files : list of str
        The input files, sorted by absolute path.
    unmatched : list of str
        The items that matched no file, in the order given.
    """
    found: dict[str, str] = {}
    unmatched: list[str] = []
    for item in inputs:
        text = str(item)
        path = Path(text)
        if path.is_dir():
            matches = sorted(
                str(p)
                for p in path.iterdir()
                if p.is_file() and p.suffix.lower() in _TRIAL_SUFFIXES
            )
        elif path.exists() or not _GLOB_CHARS.intersection(text):
            matches = [text] if path.is_file() else []
        else:
            matches = sorted(p for p in glob.glob(text, recursive=True) if Path(p).is_file())
        if not matches:
            unmatched.append(text)
        for match in matches:
            found.setdefault(os.path.realpath(match), match)
    ordered = sorted(found.items(), key=lambda kv: os.path.abspath(kv[1]))
    return [given for _, given in ordered], unmatched


def trial_folder_names(inputs: Sequence[str | Path]) -> list[str]:
    """Name each input's trial folder after its stem; clashes get ``-2``, ``-3``...

    The first input of each stem (in the order of the sorted absolute input paths) keeps
    the stem; the others get the lowest free ``<stem>-<k>``, k >= 2, in the same order.
    A stem of its own is never displaced by a numbered clash. Names do not
    depend on the order of the arguments; they are compared case-insensitively (as on
    macOS and Windows file systems). ``batch.csv`` is never used (it is the summary).

    Returns
    -------
    list of str
        One folder name per input, in the order of ``inputs``.
    """
    order = sorted(range(len(inputs)), key=lambda i: os.path.abspath(inputs[i]))
    stems = [Path(item).stem or "trial" for item in inputs]
    taken = {BATCH_CSV.lower()}
    names = [""] * len(inputs)
    for index in order:  # a file's own stem first
        if stems[index].lower() not in taken:
            taken.add(stems[index].lower())
            names[index] = stems[index]
    for index in order:  # then the clashes, numbered
        if names[index]:
            continue
        k = 2
        while f"{stems[index]}-{k}".lower() in taken:
            k += 1
        names[index] = f"{stems[index]}-{k}"
        taken.add(names[index].lower())
    return names


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, CrowdMocapError):
        text = exc.one_line()
    elif isinstance(exc, OSError) and exc.strerror:
        where = f" ({exc.filename})" if exc.filename else ""
        text = f"{exc.strerror}{where}: check the path"
    else:
        text = f"internal error {type(exc).__name__}: {exc}: rerun this trial with --debug"
    return " ".join(text.split())


def _read_marker(folder: Path) -> dict[str, Any] | None:
    """Return the folder's completion marker when it is ours, else None."""
    try:
        content = json.loads((folder / MARKER_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(content, dict) or content.get("tool") != _MARKER_TOOL:
        return None
    return content


def _write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then move it onto ``path``."""
    descriptor, temporary = tempfile.mkstemp(
        dir=path.parent, prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(descriptor, "w", encoding="utf-8", newline="") as handle:
            handle.write(text)
        os.replace(temporary, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        raise


def _write_json_atomic(path: Path, content: dict[str, Any]) -> None:
    _write_text_atomic(path, json.dumps(content, indent=2) + "\n")


def _listed_files(marker: dict[str, Any]) -> dict[str, int]:
    files = marker.get("files")
    if not isinstance(files, dict):
        return {}
    return {str(k): int(v) for k, v in files.items() if isinstance(v, int)}


def _is_complete(marker: dict[str, Any], folder: Path, task: _Task, input_sha: str) -> bool:
    """True when the marker says the folder holds this input's outputs, all present."""
    if not marker.get("complete"):
        return False
    if marker.get("input_sha256") != input_sha:
        return False
    if marker.get("config_sha256") != task.config_sha256:
        return False
    if task.report and not marker.get("report"):
        return False
    files = _listed_files(marker)
    if not files:
        return False
    for name, size in files.items():
        path = folder / name
        if not path.is_file() or path.stat().st_size != size:
            return False
    return True


def _files_in(folder: Path) -> dict[str, int]:
    """Relative path (POSIX) -> size of every file under ``folder``."""
    return {
        p.relative_to(folder).as_posix(): p.stat().st_size
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != MARKER_NAME
    }


def _install(staged: Path, target: Path, old: dict[str, Any] | None) -> None:
    """Move a complete staged trial folder into place.

    A new target appears at once (one rename). An existing target of ours is first
    marked incomplete, then its files are replaced one by one, files of the previous
    run that are no longer written are removed, and the new marker is moved in last;
    every file that a batch did not write is kept.
    """
    interrupts.check()  # an interrupt Python swallowed still stops the move
    if old is None:
        with contextlib.suppress(FileNotFoundError):
            target.rmdir()  # an empty folder
        os.rename(staged, target)
        return
    _write_json_atomic(target / MARKER_NAME, {**old, "complete": False})
    new_files = _files_in(staged)
    for name in new_files:
        destination = target / name
        destination.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged / name, destination)
    for name in _listed_files(old):
        if name not in new_files:
            with contextlib.suppress(FileNotFoundError):
                (target / name).unlink()
    os.replace(staged / MARKER_NAME, target / MARKER_NAME)


#: State of a pool worker process: once interrupted, it starts no other trial.
_WORKER = {"pool": False, "interrupted": False}


def _pool_worker_init() -> None:
    _WORKER["pool"] = True


def _run_task(task: _Task) -> BatchRow:
    """Run one trial: skip it when complete, else reconstruct it and move it into place.

    Every :class:`Exception` becomes a failed row; an interrupt propagates after the
    staging folder is removed (and a pool worker then refuses the trials queued to it).
    """
    if _WORKER["interrupted"]:
        raise KeyboardInterrupt
    try:
        return _run_task_body(task)
    except KeyboardInterrupt:
        if _WORKER["pool"]:
            _WORKER["interrupted"] = True
        raise


def _run_task_body(task: _Task) -> BatchRow:
    start = time.perf_counter()
    target = task.folder

    def row(status: str, message: str = "") -> BatchRow:
        return BatchRow(task.input, status, time.perf_counter() - start, message, str(target))

    try:
        if not task.path.is_file():
            raise InputNotFoundError(
                "Input file not found", path=task.input, hint="check the path or the glob"
            )
        input_sha = file_sha256(task.path)
        old: dict[str, Any] | None = None
        if target.exists() and not target.is_dir():
            raise OutputExistsError(
                "The trial's output path exists and is not a folder",
                path=str(target),
                hint="move it away or choose another --out",
            )
        if target.is_dir() and any(target.iterdir()):
            old = _read_marker(target)
            if old is None:
                raise OutputExistsError(
                    "The trial folder holds files that crowdmocap batch did not write",
                    path=str(target),
                    hint="move them away or choose another --out; nothing was changed",
                )
            if _is_complete(old, target, task, input_sha):
                return row("skipped", "already complete for the same input and configuration")
        with partial_folder(target.parent, target.name) as staging:
            staged = staging / "trial"
            outcome = task.runner(task.path, staged, config=task.config, report=task.report)
            if not staged.is_dir():
                raise CrowdMocapError("The reconstruction wrote no output folder", path=task.input)
            marker: dict[str, Any] = {
                "tool": _MARKER_TOOL,
                "format": _MARKER_FORMAT,
                "version": __version__,
                "complete": True,
                "input": str(task.path),
                "input_sha256": input_sha,
                "config_sha256": task.config_sha256,
                "report": task.report,
                "config": task.config.to_dict(),
                "files": _files_in(staged),
                "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            }
            if isinstance(outcome, dict):
                marker["timings"] = {str(k): float(v) for k, v in outcome.items()}
            _write_json_atomic(staged / MARKER_NAME, json.loads(json.dumps(marker, default=str)))
            _install(staged, target, old)
    except Exception as exc:  # noqa: BLE001 - one failing trial must not stop the others
        return row("failed", _one_line(exc))
    return row("done")


def write_batch_csv(path: Path, rows: Iterable[BatchRow]) -> None:
    """Write ``batch.csv`` atomically (a temporary file, then :func:`os.replace`)."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(BATCH_COLUMNS)
    for item in rows:
        writer.writerow(
            [item.input, item.status, f"{item.seconds:.3f}", item.message, item.folder]
        )
    _write_text_atomic(path, buffer.getvalue())


def _pool_context() -> Any:
    import multiprocessing

    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")


def _failed_future(task: _Task, exc: BaseException) -> BatchRow:
    return BatchRow(task.input, "failed", 0.0, _one_line(exc), str(task.folder))


def _run_in_processes(
    tasks: list[_Task], workers: int, record: Callable[[int, BatchRow], None]
) -> None:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)),
        mp_context=_pool_context(),
        initializer=_pool_worker_init,
    )
    futures = {pool.submit(_run_task, task): index for index, task in enumerate(tasks)}
    pending = set(futures)
    try:
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                index = futures[future]
                error = future.exception()
                if isinstance(error, KeyboardInterrupt):
                    raise KeyboardInterrupt
                record(index, _failed_future(tasks[index], error) if error else future.result())
    except KeyboardInterrupt:
        for future in pending:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)
        for future in pending:  # trials that finished meanwhile are recorded
            if future.done() and not future.cancelled() and future.exception() is None:
                record(futures[future], future.result())
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _dask_client(address: str) -> Any:
    try:
        from dask.distributed import Client
    except ImportError as exc:
        raise ConfigError(
            "--scheduler needs Dask distributed, which is not installed",
            hint="pip install 'crowdmocap[dask]'",
        ) from exc
    try:
        return Client(address, timeout=20, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ConfigError(
            f"Could not connect to the Dask scheduler at {address}: {exc}",
            hint="check the address and that the scheduler runs",
        ) from exc


def _run_on_dask(
    tasks: list[_Task], address: str, record: Callable[[int, BatchRow], None]
) -> None:
    client = _dask_client(address)
    from dask.distributed import as_completed

    try:
        futures = [
            client.submit(
                _run_task, task, pure=False, key=f"crowdmocap-trial-{index}-{os.getpid()}"
            )
            for index, task in enumerate(tasks)
        ]
        where = {future.key: index for index, future in enumerate(futures)}
        try:
            for future in as_completed(futures, loop=client.loop):
                index = where[future.key]
                try:
                    result = future.result()
                except Exception as exc:  # noqa: BLE001 - a lost worker fails one trial
                    result = _failed_future(tasks[index], exc)
                record(index, result)
        except KeyboardInterrupt:
            client.cancel(futures)
            raise
    finally:
        client.close()


def run_batch(
    inputs: Sequence[str | Path],
    out: str | Path,
    *,
    config: Config,
    report: bool = True,
    workers: int = 1,
    scheduler: str | None = None,
    info: Info | None = None,
    runner: Runner | None = None,
) -> list[BatchRow]:
    """Reconstruct many trials into ``out``, one folder per trial, resuming.

    Parameters
    ----------
    inputs
        Input files, folders (their ``.c3d`` and ``.csv`` files) or glob patterns.
    out
        The output tree; created when absent, resumed into when it exists.
    config
        Settings of every reconstruction (part of what makes a trial complete).
    report
        Also write each trial's ``report.html``.
    workers
        Number of worker processes (1: in this process).
    scheduler
        Address of a Dask distributed scheduler (``tcp://host:8786``); the trials run
        on its workers, which must see the same paths. Overrides ``workers``.
    info
        Called with one line per finished trial and a closing summary.
    runner
        Reconstructs one trial into a folder that does not exist yet
        (default :func:`reconstruct_trial`); with processes or Dask it must be picklable
        (a module-level function).

    Returns
    -------
    list of BatchRow
        One row per input (and per pattern that matched nothing), in input order.

    Raises
    ------
    InputNotFoundError
        When no input matches any file.
    OutputExistsError
        When ``out`` is a file.
    ConfigError
        When ``workers`` < 1, or ``scheduler`` is given without Dask or cannot be reached.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ConfigError(f"Expected workers >= 1, but got {workers!r}.")
    out = Path(out)
    files, unmatched = resolve_inputs(inputs)
    ours = os.path.realpath(out / BATCH_CSV)
    files = [f for f in files if os.path.realpath(f) != ours]  # a folder input may hold it
    if not files:
        given = ", ".join(str(i) for i in inputs) or "nothing"
        raise InputNotFoundError(
            f"No input file matches {given}", hint="check the paths or the globs"
        )
    if out.exists() and not out.is_dir():
        raise OutputExistsError(
            "The batch output path exists and is not a folder",
            path=str(out),
            hint="give --out a folder (new, or a previous batch's to resume)",
        )
    out.mkdir(parents=True, exist_ok=True)
    root = Path(os.path.abspath(out))
    say = info or (lambda text: None)
    digest = config_sha256(config)
    run = runner or reconstruct_trial
    tasks = [
        _Task(given, Path(os.path.abspath(given)), root / name, config, digest, report, run)
        for given, name in zip(files, trial_folder_names(files), strict=True)
    ]
    missing = [BatchRow(text, "failed", 0.0, f"no file matches {text}") for text in unmatched]
    for item in missing:
        say(f"batch: failed  {item.input}: {item.message}")
    results: list[BatchRow | None] = [None] * len(tasks)
    csv_path = root / BATCH_CSV
    count = 0

    def record(index: int, item: BatchRow) -> None:
        nonlocal count
        results[index] = item
        count += 1
        write_batch_csv(csv_path, missing + [r for r in results if r is not None])
        line = (
            f"batch: [{count}/{len(tasks)}] {item.status:<7} {item.input} ({item.seconds:.1f} s)"
        )
        say(f"{line}: {item.message}" if item.status == "failed" else line)

    write_batch_csv(csv_path, missing)
    if scheduler is not None:
        _run_on_dask(tasks, scheduler, record)
    elif workers > 1 and len(tasks) > 1:
        _run_in_processes(tasks, workers, record)
    else:
        for index, task in enumerate(tasks):
            record(index, _run_task(task))
    rows = missing + [r for r in results if r is not None]
    counts = {s: sum(r.status == s for r in rows) for s in BATCH_STATUSES}
    say(
        f"batch: {len(rows)} trials: {counts['done']} done, {counts['skipped']} skipped, "
        f"{counts['failed']} failed; see {csv_path}"
    )
    return rows


def _batch_config(args: Any) -> Config:
    from crowdmocap.config import load_config

    method = getattr(args, "method", None)
    base = Config.paper() if method == "paper" else Config()
    config_path = getattr(args, "config", None)
    config = load_config(config_path, base=base) if config_path else base
    return replace(config, method=method) if method else config


def run_batch_command(args: Any, info: Info, *, runner: Runner | None = None) -> int:
    """Run ``crowdmocap batch`` from parsed arguments; return the exit status.

    Parameters
    ----------
    args
        Parsed arguments: ``inputs``, ``out``, ``workers``, ``scheduler``, ``config``,
        ``method`` and ``no_report``.
    info
        Prints a line for a person.
    runner
        Replaces the reconstruction of one trial (tests).

    Returns
    -------
    int
        0 when no trial failed, 1 otherwise, 130 when interrupted.
    """
    config = _batch_config(args)
    try:
        rows = run_batch(
            list(args.inputs),
            Path(args.out),
            config=config,
            report=not getattr(args, "no_report", False),
            workers=int(getattr(args, "workers", 1) or 1),
            scheduler=getattr(args, "scheduler", None),
            info=info,
            runner=runner,
        )
    except KeyboardInterrupt:
        print(
            f"crowdmocap: error: batch interrupted ({Path(args.out) / BATCH_CSV} lists the "
            "finished trials): rerun the same command to resume",
            file=sys.stderr,
        )
        return 130
    return 1 if any(r.status == "failed" for r in rows) else 0
