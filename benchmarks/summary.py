"""Every benchmark in its quick mode, and one table: benchmark, case, target, measured ratio, met or not.

    .venv/bin/python benchmarks/summary.py [--only morph,kinegraph] [--log DIR] [--timeout 600]
        [--blender /var/cache/debian-blender/blender]

Each benchmark runs in its own process with `--quick` (smaller scenes, fewer rounds: the whole run takes a few
minutes on an idle 2-core machine) under the Python given by --python (default: this one, which needs bpy for
most). A benchmark states its targets itself in `SUMMARY | ...` lines (timing.summary); for the others the
ratios they print are read from their tables, with the target their docstring or user page states ("none
stated" where there is none). The ratios come from one run each, interleaved with their reference (timing.py),
so they hold under load better than the times do; the load average is printed before and after. With --blender
(a Blender executable, e.g. Debian's 4.3) the morph's compositor rows are measured inside it too (`blender -b -P`).
"""
from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from timing import SUMMARY_TAG  # noqa: E402


@dataclass(frozen=True)
class Row:
    """One line of the table."""

    benchmark: str
    case: str
    target: str
    measured: str
    met: str


def _summary_lines(name: str, text: str) -> list[Row]:
    """The `SUMMARY | benchmark | case | target | measured | met` lines a benchmark printed."""
    rows = []
    for line in text.splitlines():
        if line.startswith(SUMMARY_TAG + " |"):
            parts = [p.strip() for p in line.split("|")[1:]]
            if len(parts) == 5:
                rows.append(Row(*parts))
    return rows


def _ratios(pattern: str, case: str, target: str = "none stated",
            limit: Callable[[float], bool] | None = None, worst: Callable = max) -> Callable[[str, str], list[Row]]:
    """An extractor of the ratio captured by `pattern` (the worst of all its matches) as one row."""
    def extract(name: str, text: str) -> list[Row]:
        found = [float(m) for m in re.findall(pattern, text, re.MULTILINE)]
        if not found:
            return []
        value = worst(found)
        met = "-" if limit is None else ("met" if limit(value) else "NOT met")
        return [Row(name, case, target, f"{value:.2f}", met)]
    return extract


def _both(*extractors: Callable[[str, str], list[Row]]) -> Callable[[str, str], list[Row]]:
    """All rows of several extractors (the SUMMARY lines first)."""
    return lambda name, text: [row for ex in extractors for row in ex(name, text)]


NUMBER = r"([0-9]+(?:\.[0-9]+)?)"

BENCHMARKS: dict[str, tuple[str, list[str], Callable[[str, str], list[Row]]]] = {
    "morph": ("bench_morph.py", ["--quick", "--compositor"], _summary_lines),
    "kinegraph": ("bench_kinegraph.py", ["--quick"], _summary_lines),
    "barr": ("bench_barr.py", ["--quick"],
             _ratios(rf"^\w+\s+[0-9.]+\s+[0-9.]+\s+{NUMBER}\s+[0-9.]+$", "worst KeyAnim / Simple Deform (wall)",
                     "<= 1.2", lambda r: r <= 1.2)),
    "ffd": ("bench_ffd.py", ["--quick"],
            _ratios(rf"ratio KeyAnim FFD / Lattice modifier: {NUMBER}x", "KeyAnim FFD / Lattice modifier",
                    "<= 1.5", lambda r: r <= 1.5)),
    "rotation": ("bench_rotation.py", ["--quick"],
                 _ratios(rf"^[A-Z_]+\s+[A-Z_]+\s+\d+\s+[0-9.]+\s+[0-9.]+\s+\d+\s+[0-9.]+\s+[0-9.]+\s+{NUMBER}",
                         "fewest keys: per-frame bake / KeyAnim keys", ">= 1 (fewer keys than a bake)",
                         lambda r: r >= 1.0, worst=min)),
    "path": ("bench_path.py", ["--quick"],
             _both(_ratios(rf"bake keys / GAUSS keys = {NUMBER}", "per-frame bake / GAUSS keys",
                           ">= 1 (fewer keys than a bake)", lambda r: r >= 1.0),
                   _ratios(rf"GAUSS time / bake time = {NUMBER}", "GAUSS time / bake time"))),
    "typed": ("bench_typed.py", ["--quick"],
              _ratios(rf"time ratio\s+{NUMBER}", "worst colour apply / per-frame bake time")),
    "constraints": ("bench_constraints.py", ["--quick"],
                    _ratios(rf"time KeyAnim / Blender {NUMBER}x", "KeyAnim / Blender constraint stack")),
    "ik": ("bench_ik.py", ["--quick"],
           _ratios(rf"time KeyAnim / Blender\s+{NUMBER}x", "worst IK bake KeyAnim / Blender IK + nla.bake")),
    "kinematics": ("bench_kinematics.py", ["--quick"],
                   _ratios(rf"Blender / core\s+{NUMBER}x", "smallest Blender / core time", ">= 1",
                           lambda r: r >= 1.0, worst=min)),
    "dynamics": ("bench_dynamics.py", ["--quick"],
                 _both(_ratios(rf"charged particles .*ratio ours/Blender {NUMBER}",
                               "charged particles KeyAnim / Blender particle system (ms per frame)"),
                       _ratios(rf"rigid boxes on .*ratio ours/Blender {NUMBER}",
                               "colliding rigid boxes KeyAnim / Blender rigid-body world (ms per frame)"))),
    "bodies": ("bench_bodies.py", ["--quick"],
               lambda name, text: [Row(name, "core only (bench_dynamics compares with Blender)", "-", "-", "-")]
               if "ms per frame" in text else []),
    "deform_quality": ("bench_deform_quality.py", ["--quick"],
                       _ratios(rf"^\s+Bézier.*\s{NUMBER}\s+[0-9.]+s$",
                               "curve refinement: adaptive / uniform halving control points",
                               "<= 1 (no more points than uniform)", lambda r: r <= 1.0)),
}
"""name: (script, arguments, extractor of the rows from its output)."""

EXECUTABLE_BENCHMARKS: dict[str, tuple[str, list[str], Callable[[str, str], list[Row]]]] = {
    "morph-blender": ("bench_morph.py", ["--quick", "--compositor-only"], _summary_lines),
    "morph-hosts": ("bench_morph_hosts.py", ["--quick", "--host", "{blender}"], _summary_lines),
}
"""Run with --blender (a Blender executable): inside it (blender -b --factory-startup -P script -- args), or under
--python with the executable in the arguments ("{blender}") for a script that starts it itself."""


def run(name: str, python: str, timeout: float, log: Path | None, blender: str = "") -> tuple[list[Row], float]:
    """Run one benchmark (under `python`, or inside the executable `blender` for EXECUTABLE_BENCHMARKS); its rows
    (a row saying why when it gave none) and the seconds it took."""
    script, args, extract = BENCHMARKS.get(name) or EXECUTABLE_BENCHMARKS[name]
    command = [python, str(HERE / script), *args]
    if name in EXECUTABLE_BENCHMARKS:
        if "{blender}" in args:
            command = [python, str(HERE / script), *(blender if a == "{blender}" else a for a in args)]
        else:
            command = [blender, "-b", "--factory-startup", "-P", str(HERE / script), "--", *args]
    started = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True,
                              timeout=timeout, cwd=HERE.parent)
        text, note = done.stdout + done.stderr, "" if done.returncode == 0 else f"exit {done.returncode}"
    except subprocess.TimeoutExpired as exc:
        text, note = (exc.stdout or b"").decode(errors="replace") if isinstance(exc.stdout, bytes) else \
            (exc.stdout or ""), f"timed out after {timeout:g} s"
    seconds = time.perf_counter() - started
    if log is not None:
        (log / f"{name}.log").write_text(text)
    rows = extract(name, text)
    if note or not rows:
        rows.append(Row(name, note or "no ratio printed", "-", "-", "-"))
    return rows, seconds


def main() -> int:
    """Run the benchmarks and print the table; 0."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="comma-separated benchmark names (default: all): "
                        + ", ".join(BENCHMARKS))
    parser.add_argument("--python", default=sys.executable, help="the Python (with bpy) that runs them")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per benchmark")
    parser.add_argument("--log", help="directory for each benchmark's whole output")
    parser.add_argument("--blender", default="", help="a Blender executable (e.g. Debian's 4.3) that also runs "
                        + ", ".join(EXECUTABLE_BENCHMARKS))
    opts = parser.parse_args()
    names = [n.strip() for n in opts.only.split(",") if n.strip()] or list(BENCHMARKS)
    if opts.blender and not opts.only:
        names += list(EXECUTABLE_BENCHMARKS)
    unknown = [n for n in names if n not in BENCHMARKS and n not in EXECUTABLE_BENCHMARKS]
    if unknown:
        parser.error(f"unknown benchmarks {unknown}; known: {', '.join(BENCHMARKS)}")
    log = Path(opts.log) if opts.log else None
    if log is not None:
        log.mkdir(parents=True, exist_ok=True)
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs", flush=True)
    rows: list[Row] = []
    for name in names:
        if name in EXECUTABLE_BENCHMARKS and not opts.blender:
            parser.error(f"{name} needs --blender")
        got, seconds = run(name, opts.python, opts.timeout, log, opts.blender)
        print(f"  {name}: {seconds:.0f} s", flush=True)
        rows += got
    print(f"load average after: {os.getloadavg()[0]:.2f}\n")
    widths = [max(len(getattr(r, f)) for r in rows + [Row("benchmark", "case", "target", "measured", "met")])
              for f in ("benchmark", "case", "target", "measured", "met")]
    header = Row("benchmark", "case", "target", "measured", "met")
    for row in [header] + rows:
        cells = (row.benchmark, row.case, row.target, row.measured, row.met)
        print("  ".join(c.ljust(w) if i < 3 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths))))
    return 0


if __name__ == "__main__":
    sys.exit(main())
