"""Render the benchmark's results JSON as the table of ``docs/performance.md``.

usage: python scripts/bench_table.py [RESULTS.json] [--write docs/performance.md]

Without ``--write`` the table is printed; with it, the part of the file between
``<!-- bench:begin -->`` and ``<!-- bench:end -->`` is replaced.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

BEGIN = "<!-- bench:begin -->"
END = "<!-- bench:end -->"
MB = 1024 * 1024
STAGES = ("read", "align", "label", "estimate", "write")


def _s(value: float | None) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.2f}" if value < 100 else f"{value:.0f}"


def render(content: dict[str, Any]) -> str:
    m = content.get("machine", {})
    lines = [
        f"Measured {m.get('date_utc', '?')} on {m.get('cpu', '?')} "
        f"({m.get('cpu_count', '?')} cores, {m.get('memory_bytes', 0) / 2**30:.0f} GiB), "
        f"{m.get('platform', '?')}, Python {m.get('python', '?')}, numpy {m.get('numpy', '?')}, "
        f"crowdmocap {m.get('crowdmocap', '?')}" + (" -- QUICK subset" if m.get("quick") else ""),
        "",
        "| trial | file MB | fragments | valid samples | "
        + " | ".join(f"{s} s" for s in STAGES)
        + " | reconstruct s | c3d stream s | fromfile s | ratio | CPU ratio | peak MB"
        + " | peak / file |",
        "|---|---:|---:|---:|" + "---:|" * len(STAGES) + "---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, r in content.get("trials", {}).items():
        stages = r.get("stage_seconds", {})
        lines.append(
            f"| {name} | {r['file_bytes'] / MB:.0f} | {r['n_fragments']} | {r['n_samples']:,} | "
            + " | ".join(_s(stages.get(s)) for s in STAGES)
            + f" | {_s(r['command_seconds'])} | {_s(r['c3d_stream_seconds'])} | "
            f"{_s(r['fromfile_seconds'])} | {r['ratio_to_c3d_stream']:.2f} | "
            f"{r.get('ratio_cpu_to_c3d_stream', float('nan')):.2f} | "
            f"{r['command_peak_rss_bytes'] / MB:.0f} | {r['peak_over_file']:.2f} |"
        )
    scaling = content.get("scaling") or {}
    if scaling.get("trials"):
        stage_text = ", ".join(f"{k} {v:.2f}" for k, v in scaling["stage_exponents"].items())
        lines += [
            "",
            f"Scaling series ({', '.join(scaling['trials'])}): pipeline CPU time grows as "
            f"valid samples^{scaling['pipeline_exponent']:.2f} (wall "
            f"^{scaling.get('pipeline_wall_exponent', float('nan')):.2f}, whole command "
            f"^{scaling['command_exponent']:.2f}; stages: {stage_text or '-'}); "
            "CPU microseconds per valid sample: "
            + ", ".join(f"{v:.2f}" for v in scaling["microseconds_per_sample"])
            + ".",
        ]
    return "\n".join(lines)


def update_docs(results: Path, doc: Path) -> None:
    """Replace the table between the markers of ``doc`` by the one of ``results``."""
    table = render(json.loads(Path(results).read_text()))
    text = doc.read_text(encoding="utf-8") if doc.is_file() else f"{BEGIN}\n{END}\n"
    if BEGIN not in text or END not in text:
        text = text.rstrip("\n") + f"\n\n{BEGIN}\n{END}\n"
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    doc.write_text(f"{head}{BEGIN}\n{table}\n{END}{tail}", encoding="utf-8")


def main(argv: list[str]) -> int:
    args = list(argv)
    target = None
    if "--write" in args:
        at = args.index("--write")
        target = Path(args[at + 1])
        del args[at : at + 2]
    results = (
        Path(args[0])
        if args
        else Path(__file__).resolve().parents[1] / "docs" / "performance.json"
    )
    if target is None:
        print(render(json.loads(results.read_text())))
    else:
        update_docs(results, target)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
