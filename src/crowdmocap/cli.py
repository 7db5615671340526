"""The ``crowdmocap`` command line: a thin layer over the public API.

Every :class:`~crowdmocap.errors.CrowdMocapError` becomes one line on stderr,
``crowdmocap: error: <what> (<file>): <fix>``, and exit status 1; usage errors exit 2;
``--debug`` shows the traceback. Heavy modules are imported only by the command that
needs them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from crowdmocap import __version__, interrupts
from crowdmocap.console import Console
from crowdmocap.errors import CrowdMocapError

PROG = "crowdmocap"

EXAMPLES = """examples:
  crowdmocap simulate --participants 16 --seconds 30 --seed 1 --out trial.c3d
  crowdmocap reconstruct trial.c3d --out trial_out
  crowdmocap reconstruct labeled.c3d --out out --method paper --no-report
  crowdmocap inspect trial.c3d --json
  crowdmocap evaluate labeling trial.truth trial_out
"""


def _add_common(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument("-q", "--quiet", action="store_true", help="print only errors")
    group.add_argument("-v", "--verbose", action="store_true", help="print stage timings")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from exc
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number >= 1, got {value}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``crowdmocap`` command."""
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Label raw crowd motion capture and reconstruct one continuous "
        "trajectory per participant (after Lemercier et al.).",
        epilog=EXAMPLES,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    rec = commands.add_parser(
        "reconstruct",
        help="label (when raw) and reconstruct a trial",
        description="Read a C3D file or a Vicon Nexus trajectories CSV, label it when it "
        "is raw, estimate each participant's position at every frame and write "
        "trajectories.csv, markers.csv, alignment.json, summary.json, trajectories.txt, "
        "labeled.c3d and report.html into --out.",
        epilog="examples:\n  crowdmocap reconstruct trial.c3d --out trial_out\n"
        "  crowdmocap reconstruct trial.c3d --out out --participants 28 --force\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    rec.add_argument("input", metavar="INPUT", help="C3D file or Nexus trajectories CSV")
    rec.add_argument("--out", required=True, metavar="DIR", help="output folder (absent or empty)")
    rec.add_argument("--participants", type=_positive_int, metavar="N", help="exact count")
    rec.add_argument("--method", choices=("default", "paper"), default=None)
    rec.add_argument("--config", metavar="FILE", help="TOML settings")
    rec.add_argument("--overrides", metavar="FILE", help="TOML labeling overrides")
    rec.add_argument("--units", choices=("mm", "cm", "m"), help="units when the file has none")
    rec.add_argument("--force", action="store_true", help="replace the files this tool writes")
    rec.add_argument("--no-report", action="store_true", help="skip report.html")
    _add_common(rec)
    rec.set_defaults(func=_cmd_reconstruct)

    ins = commands.add_parser(
        "inspect",
        help="describe a capture file",
        description="Print the points, frames, rate, units and fragments of a capture.",
    )
    ins.add_argument("input", metavar="INPUT")
    ins.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ins.add_argument("--units", choices=("mm", "cm", "m"), help="units when the file has none")
    _add_common(ins)
    ins.set_defaults(func=_cmd_inspect)

    sim = commands.add_parser(
        "simulate",
        help="simulate a raw crowd capture with its ground truth",
        description="Write TRIAL.c3d (a raw capture) and TRIAL.truth/ (its ground truth).",
        epilog="example:\n  crowdmocap simulate --participants 28 --seconds 60 --seed 3 "
        "--out dense.c3d\n",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_simulate_arguments(sim)
    _add_common(sim)
    sim.set_defaults(func=_cmd_simulate)

    ev = commands.add_parser("evaluate", help="the paper's evaluations")
    evs = ev.add_subparsers(dest="evaluation", metavar="EVALUATION", required=True)
    rob = evs.add_parser("robustness", help="error against marker loss (paper Fig. 6)")
    rob.add_argument("--quick", action="store_true", help="fewer cells, 3 replicates")
    rob.add_argument("--out", required=True, metavar="DIR")
    rob.add_argument("--force", action="store_true")
    rob.add_argument("--seed", type=int, default=0)
    _add_common(rob)
    rob.set_defaults(func=_cmd_evaluate_robustness)
    ovr = evs.add_parser("overall", help="degraded-trial test (paper section 4.2)")
    ovr.add_argument("trials", nargs="*", metavar="GOOD.c3d BAD.c3d")
    ovr.add_argument("--out", required=True, metavar="DIR")
    ovr.add_argument("--force", action="store_true")
    ovr.add_argument("--seed", type=int, default=0)
    _add_common(ovr)
    ovr.set_defaults(func=_cmd_evaluate_overall)
    lab = evs.add_parser("labeling", help="grade a reconstruction against a truth")
    lab.add_argument("truth", metavar="TRUTH_DIR")
    lab.add_argument("result", metavar="RESULT_DIR")
    _add_common(lab)
    lab.set_defaults(func=_cmd_evaluate_labeling)

    bat = commands.add_parser(
        "batch",
        help="reconstruct many trials",
        description="Reconstruct many trials into one folder per trial; resumes.",
    )
    bat.add_argument("inputs", nargs="+", metavar="INPUTS", help="files or globs")
    bat.add_argument("--out", required=True, metavar="DIR")
    bat.add_argument("--workers", type=_positive_int, default=1, metavar="N")
    bat.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler address")
    bat.add_argument("--config", metavar="FILE")
    bat.add_argument("--method", choices=("default", "paper"), default=None)
    bat.add_argument("--no-report", action="store_true")
    _add_common(bat)
    bat.set_defaults(func=_cmd_batch)
    return parser


def _add_simulate_arguments(parser: argparse.ArgumentParser) -> None:
    try:
        from crowdmocap.simulation.cli_args import add_simulate_arguments
    except ImportError:  # the simulator is optional for the parser's construction
        parser.add_argument("--participants", type=_positive_int, required=True)
        parser.add_argument("--seconds", type=float, required=True)
        parser.add_argument("--seed", type=int, required=True)
        parser.add_argument("--out", required=True)
        return
    add_simulate_arguments(parser)


def _verbosity(args: argparse.Namespace) -> int:
    return -1 if getattr(args, "quiet", False) else (1 if getattr(args, "verbose", False) else 0)


def _load_config(args: argparse.Namespace) -> Any:
    from dataclasses import replace

    from crowdmocap.config import Config, load_config

    base = Config.paper() if getattr(args, "method", None) == "paper" else Config()
    config = load_config(args.config, base=base) if getattr(args, "config", None) else base
    changes: dict[str, Any] = {}
    if getattr(args, "method", None):
        changes["method"] = args.method
    if getattr(args, "units", None):
        changes["units"] = args.units
    if getattr(args, "participants", None):
        changes["participants"] = args.participants
    return replace(config, **changes) if changes else config


def _cmd_reconstruct(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.pipeline import reconstruct

    config = _load_config(args)
    result = reconstruct(
        args.input,
        args.out,
        config=config,
        overrides_path=args.overrides,
        force=args.force,
        report=not args.no_report,
        on_stage=console.stage,
    )
    console.done()
    for warning in result.warnings:
        console.info(f"{PROG}: warning: {warning}")
    if console.verbosity >= 0:
        print(summary_table(result), file=sys.stdout)
        print(f"outputs in {Path(args.out)}", file=sys.stdout)
    return 0


def summary_table(result: Any) -> str:
    """Return the closing per-participant table of a reconstruction."""
    from crowdmocap.data import SOURCES
    from crowdmocap.pipeline import summarize

    summary = summarize(result)
    people = summary["participants"]
    header = f"{'participant':<12} {'seen':>6} {'longest gap':>12}  " + " ".join(
        f"{s[:6]:>6}" for s in SOURCES
    )
    lines = [header, "-" * len(header)]
    for name, item in people.items():
        counts = item["frames_by_source"]
        lines.append(
            f"{name:<12} {100 * item['share_with_markers']:5.1f}% "
            f"{item['longest_gap_s']:10.2f} s  " + " ".join(f"{counts[s]:>6}" for s in SOURCES)
        )
    trial = summary["trial"]
    lines.append(
        f"{trial['n_participants']} participants, {trial['n_frames']} frames at "
        f"{trial['frame_rate']:g} Hz, floor tilt {trial['floor_tilt_deg']:.2f} deg, "
        f"{trial['fragments_by_status'].get('ghost', 0)} ghost fragments"
    )
    return "\n".join(lines)


def _cmd_inspect(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.io import inspect_capture

    info = inspect_capture(args.input, units=args.units)
    if args.json:
        print(json.dumps(info))
    else:
        width = max(len(k) for k in info)
        for key, value in info.items():
            print(f"{key:<{width}}  {value}")
    return 0


def _cmd_simulate(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.simulation.cli_args import run_simulate

    return int(run_simulate(args))


def _cmd_evaluate_robustness(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.evaluation.commands import run_robustness

    return int(run_robustness(args, console.info))


def _cmd_evaluate_overall(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.evaluation.commands import run_overall

    return int(run_overall(args, console.info))


def _cmd_evaluate_labeling(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.evaluation.commands import run_labeling

    return int(run_labeling(args, console.info))


def _cmd_batch(args: argparse.Namespace, console: Console) -> int:
    from crowdmocap.batch import run_batch_command

    return int(run_batch_command(args, console.info))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    stages = ("read", "align", "label", "estimate", "write")
    console = Console(_verbosity(args), stages=stages if args.command == "reconstruct" else ())
    func: Callable[[argparse.Namespace, Console], int] = args.func
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            status = func(args, console)
        for item in caught:
            console.info(f"{PROG}: warning: {item.message}")
        return status
    except CrowdMocapError as exc:
        if args.debug:
            raise
        console.clear()
        print(f"{PROG}: error: {exc.one_line()}", file=sys.stderr)
        return 1
    except OSError as exc:
        if args.debug:
            raise
        where = f" ({exc.filename})" if getattr(exc, "filename", None) else ""
        print(f"{PROG}: error: {exc.strerror or exc}{where}: check the path", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        console.clear()
        print(INTERRUPTED, file=sys.stderr)
        return 130
    except Exception as exc:  # last resort: one line, never a traceback
        if args.debug:
            raise
        console.clear()
        print(
            f"{PROG}: error: internal error {type(exc).__name__}: {exc}: "
            "rerun with --debug and report it",
            file=sys.stderr,
        )
        return 1


INTERRUPTED = f"{PROG}: error: interrupted: nothing was written"


def run() -> None:
    """Entry point of the ``crowdmocap`` command: exit with :func:`main`'s status.

    An interrupt (Ctrl-C) at any moment, even while Python is still importing, ends the
    process with status 130 and one line; outputs are staged, so nothing partial stays.
    """
    interrupts.install()
    try:
        status = main()
    except KeyboardInterrupt:
        status = 130
        print(INTERRUPTED, file=sys.stderr)
    sys.stdout.flush()
    sys.stderr.flush()
    # Exit at once: an interrupt that lands in the interpreter's own shutdown would
    # otherwise end the process by the signal instead of the status.
    os._exit(status)


if __name__ == "__main__":  # pragma: no cover
    run()
