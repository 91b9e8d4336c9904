"""The morph core's frame inside Blender executables (Debian's 4.3, 5.2) against the same frame in the bpy wheel's
Python, as ratios from calls interleaved across the live processes.

    .venv/bin/python benchmarks/bench_morph_hosts.py [--quick] [--rounds 7] [--host /var/cache/debian-blender/blender]

Two Pythons cannot share one process, so one process per host stays alive for the whole run: the wheel's Python
(this one) and each executable (`blender -b --factory-startup -P this -- --serve`). Each builds the cases, runs
each once and waits; then, round by round and case by case, this process asks each host in turn (the order
alternating between rounds) for one timed call, so consecutive calls of the hosts see the same load; all rounds
of one image size run before the next size's, as a bake keeps one size (the core keeps its whole-frame work arrays
per size: sample.FrameArrays; sizes taking turns made the 1080p mesh frame 1.31x the wheel instead of 1.2). A host's
ratio is the median over rounds of its time over the wheel's time of the same round and case (wall, and CPU time
over all threads). Whole processes run one after another (this benchmark until 16c3854) moved the ratio by 0.2
between runs on the shared 2-core machine, the load changing between one process and the next.
Cases: the feature frame (20 line pairs, adaptive field) and the mesh frame (8x8) in file values, and a
linear-light sequence frame, at 1920x1080 (and 512x512 without --quick; until 20d5b00 the 512x512 frames read the
1080p image, bound late). Each is called the way the bakes' loops
call the core: every frame written into one kept `out=` array (Baked Frames passes one to morph_sequence, Baked
Warps a pair to warp_pair), so that no frame allocates an array of 8 MiB or more (under Blender 4.3's jemalloc
each such array is page-faulted in anew: docs/engineering/morph.md, fifth session).
Target (issue 23): inside Debian's Blender 4.3 within 1.1x of the wheel; the SUMMARY line carries the worst case.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import numpy as np  # noqa: E402

TAG = "HOSTTIMES"
DEFAULT_HOSTS = ("/var/cache/debian-blender/blender", "/var/cache/debian-blender-sid/blender")


def cases(sizes: list) -> dict:
    """name: a call computing one frame, for each size."""
    import bench_morph as bench
    from keyanim_addon.core.morph import frames as morph
    out = {}
    for w, h in sizes:
        img = bench.test_image(w, h).astype(np.float32) / 255
        src, dst = bench.random_lines(w, h, 20)
        mesh = bench.grid(w, h, 8)
        feature = morph.MorphSpec("FEATURE", src, dst)
        mesh_spec = morph.MorphSpec("MESH", mesh, bench.jittered(mesh, 0.25))
        kept = np.empty_like(img)                   # the bakes' one output array for all frames
        frame = (lambda i, s, k: lambda: morph.morph_frame(i, i, s, 0.5, 0.5, out=k))   # bound now, not late
        out[f"{w}x{h} feature frame"] = frame(img, feature, kept)
        out[f"{w}x{h} mesh frame"] = frame(img, mesh_spec, kept)
        linear = morph.morph_sequence(img, img, feature, 10_000, 4_000, blend_space="LINEAR", out=kept)
        out[f"{w}x{h} feature linear-light sequence frame"] = lambda it=linear: next(it)
    return out


def serve(quick: bool) -> None:
    """Build the cases, run each once, then time one call per case name read from stdin (one TAG line of JSON each,
    [wall, cpu] seconds) until stdin ends."""
    try:                 # Blender's libraries loaded in the wheel too, as in an executable
        import bpy
        version = bpy.app.version_string
    except ImportError:
        version = ""
    from keyanim_addon.core.morph import sample
    calls = cases([(1920, 1080)] if quick else [(512, 512), (1920, 1080)])
    for call in calls.values():
        call()
    print(TAG, json.dumps({"version": version, "python": platform.python_version(), "numpy": np.__version__,
                           "threads": sample.THREADS, "cases": list(calls)}), flush=True)
    for line in sys.stdin:
        name = line.strip()
        if not name:
            break
        wall, cpu = time.perf_counter(), time.process_time()
        calls[name]()
        print(TAG, json.dumps([time.perf_counter() - wall, time.process_time() - cpu]), flush=True)


class Host:
    """One live serve process and its TAG lines."""

    def __init__(self, command: list, wheel: bool) -> None:
        """Start it and read its header (ValueError with its output if it printed none)."""
        self.command = command
        self.proc = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, cwd=ROOT)
        self.record = self._read()
        self.record["host"] = (f"bpy {self.record['version']} wheel" if wheel else
                               f"Blender {self.record['version']} executable ({command[0]})")

    def _read(self):
        """The next TAG line's JSON."""
        seen = []
        for line in self.proc.stdout:
            if line.startswith(TAG + " "):
                return json.loads(line[len(TAG) + 1:])
            seen.append(line)
        raise ValueError(f"{self.command[0]} printed no {TAG} line (exit {self.proc.wait()}):\n"
                         f"{''.join(seen)[-2000:]}")

    def time(self, name: str) -> list:
        """[wall, cpu] seconds of one call of case `name`."""
        self.proc.stdin.write(name + "\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        """End the process (an empty line, then stdin closed)."""
        try:
            self.proc.stdin.write("\n")
            self.proc.stdin.close()
        except OSError:
            pass
        self.proc.wait(timeout=60)


def main() -> int:
    """Interleave the hosts' calls for some rounds and print each case's ratio to the wheel; 0."""
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="1920x1080 only (benchmarks/summary.py)")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds (one call per host and case each)")
    parser.add_argument("--host", action="append", default=[], help="a Blender executable (default: Debian's 4.3 "
                        "and 5.2 wrappers that exist)")
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.serve:
        serve(args.quick)
        return 0
    hosts = args.host or [h for h in DEFAULT_HOSTS if os.path.exists(h)]
    flags = ["--serve"] + (["--quick"] if args.quick else [])
    script = str(Path(__file__).resolve())
    commands = [[sys.executable, script, *flags]]
    commands += [[h, "-b", "--factory-startup", "-P", script, "--", *flags] for h in hosts]
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs; {args.rounds} rounds, one call per case "
          f"of the wheel's Python and {len(hosts)} executable(s) in turn, each a live process", flush=True)
    live = []
    try:
        for i, command in enumerate(commands):
            live.append(Host(command, i == 0))
        names = live[0].record["cases"]
        times = [{name: [] for name in names} for _ in live]
        sizes = list(dict.fromkeys(name.split()[0] for name in names))
        for size in sizes:      # all rounds of one image size, then the next: a bake keeps one size (its kept arrays)
            for r in range(args.rounds):
                for name in (n for n in names if n.split()[0] == size):
                    order = range(len(live)) if r % 2 == 0 else reversed(range(len(live)))
                    for k in order:
                        times[k][name].append(live[k].time(name))
                print(f"  {size} round {r + 1}: load average {os.getloadavg()[0]:.2f}", flush=True)
    finally:
        for host in live:
            host.close()
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    base = live[0].record
    from timing import summary
    for k, host in enumerate(live):
        first = host.record
        print(f"\n{first['host']} (Python {first['python']}, numpy {first['numpy']}, {first['threads']} threads)")
        print(f"{'case':44} {'ms':>8} {'CPU ms':>8} {'/ wheel':>8} {'CPU / wheel':>12}")
        worst = 0.0
        for name in names:
            mine, wheel = times[k][name], times[0][name]
            wall = statistics.median(t[0] for t in mine)
            cpu = statistics.median(t[1] for t in mine)
            ratio = statistics.median(a[0] / b[0] for a, b in zip(mine, wheel))
            cpu_ratio = statistics.median(a[1] / b[1] for a, b in zip(mine, wheel))
            worst = max(worst, ratio)
            print(f"{name:44} {wall * 1e3:8.1f} {cpu * 1e3:8.1f} {ratio:8.2f} {cpu_ratio:12.2f}")
        if k:
            case = f"core frame in Blender {first['version']} / bpy {base['version']} wheel (worst case)"
            summary("morph", case, "<= 1.1", worst, worst <= 1.1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
