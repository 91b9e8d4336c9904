"""IK bake within joint limits: the new bake (core.kinematics.ik through dh.bake_ik) against the old one.

    python benchmarks/bench_ik.py [--frames 10000] [--seed 3] [--start rest|path|both]

Arm: the PUMA 560 with its textbook joint limits (tests/core/test_ik.py gives the table and its sources).
Targets: the FK of a smooth joint path within the limits (sines of 0.002-0.008 rad per frame, 95 % of each
joint's range, at most about 0.02 rad per frame), so that every frame is reachable; the bake starts from the rest
pose (q = 0, the usual start of a rig; the path's own first pose is on another branch) and from the path's first
pose. Position targets, and position + orientation targets (the path's end frames).
Old: the bake as it was before issue 18 (dh.solve_ik, damped least squares with limits clamped and two nudged
restarts, warm-started in the same 16-frame stretches), kept here as `old_bake`. New: dh.bake_ik.
Printed per case: time per frame, frames reached (error within 1e-6 of the reach, FK by dh.forward), largest
error, frames whose joints jump by more than 0.25 rad (reported as flips by the new bake), and the ratios.
Bpy-free; no Blender needed (bench_kinematics.py compares the bake with Blender's IK constraint + nla.bake).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from keyanim_addon.core.common.hermite_fit import hermite_eval  # noqa: E402
from keyanim_addon.core.kinematics import dh  # noqa: E402
from tests.core.test_ik import puma560  # noqa: E402  (the arm's table and its sources)

TOL = 1e-6


def path(chain: dh.DHChain, frames: int, seed: int) -> np.ndarray:
    """A smooth joint trajectory (frames, n) within the limits."""
    rng = np.random.default_rng(seed)
    w, phase = rng.uniform(0.002, 0.008, chain.n), rng.uniform(0, 2 * np.pi, chain.n)
    mid, half = (chain.lower + chain.upper) / 2, (chain.upper - chain.lower) / 2
    return mid + 0.95 * half * np.sin(w * np.arange(frames)[:, None] + phase)


def old_bake(chain: dh.DHChain, targets: np.ndarray, q0: np.ndarray, orientations=None, stride: int = 16,
             jump: float = 0.25) -> np.ndarray:
    """The bake before issue 18: dh.solve_ik warm-started frame to frame in stretches of `stride` (joint values)."""
    n = len(targets)
    q_all, reached = np.empty((n, chain.n)), np.empty(n, dtype=bool)
    unit = np.where(chain.revolute, 1.0, chain.reach)

    def solve(idx: np.ndarray, start: np.ndarray) -> None:
        res = dh.solve_ik(chain, targets[idx], start, tol=TOL,
                          orientations=None if orientations is None else orientations[idx])
        q_all[idx], reached[idx] = res.q, res.reached

    solve(np.array([0]), q0)
    first = 0
    while first < n - 1:
        ends = np.append(np.arange(first, n - 1, stride), n - 1)
        for a, b in zip(ends[:-1], ends[1:]):
            solve(np.array([b]), q_all[a])
        inner = np.setdiff1d(np.arange(first, n), ends)
        if len(inner):
            slopes = np.gradient(q_all[ends], ends, axis=0, edge_order=2 if len(ends) > 2 else 1)
            solve(inner, hermite_eval(inner.astype(float), ends.astype(float), q_all[ends], slopes))
        first = n - 1
        for a, b in zip(ends[:-1], ends[1:]):
            step = np.max(np.abs(np.diff(q_all[a:b + 1], axis=0)) / unit)
            if step > jump or (reached[a] and reached[b] and not reached[a + 1:b].all()):
                for k in range(a + 1, b + 1):
                    solve(np.array([k]), q_all[k - 1])
                first = b
                break
    return q_all


def measure(chain: dh.DHChain, q: np.ndarray, frames: np.ndarray, orient: bool) -> tuple[float, float, int]:
    """Share of frames reached (by dh.forward), largest error / reach, frames jumping by more than 0.25 rad."""
    end = dh.forward(chain, q)[:, -1]
    pos = np.linalg.norm(end[:, :3, 3] - frames[:, :3, 3], axis=1)
    if orient:
        fro = np.linalg.norm(end[:, :3, :3] - frames[:, :3, :3], axis=(1, 2))
        pos = np.hypot(pos, chain.reach * 2 * np.arcsin(np.minimum(fro / (2 * np.sqrt(2)), 1.0)))
    steps = np.max(np.abs(np.diff(q, axis=0)), axis=1)
    return float(np.mean(pos <= TOL * chain.reach)), float(pos.max() / chain.reach), int(np.sum(steps > dh.BAKE_JUMP))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="bench_ik.py", description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=10000)
    parser.add_argument("--seed", type=int, default=3)
    parser.add_argument("--start", choices=("rest", "path", "both"), default="both",
                        help="bake from the rest pose, from the path's first pose, or both")
    opts = parser.parse_args(argv)
    if opts.frames < 2:
        raise ValueError("need at least two frames")
    chain = puma560()
    q_path = path(chain, opts.frames, opts.seed)
    frames = dh.forward(chain, q_path)[:, -1]
    rows = []
    for orient in (False, True):
        rot = frames[:, :3, :3] if orient else None
        starts = [("rest pose", np.zeros(chain.n)), ("path start", q_path[0])]
        for start_name, q0 in [s for s in starts if opts.start == "both" or s[0].startswith(opts.start)]:
            t0 = time.perf_counter()
            q_old = old_bake(chain, frames[:, :3, 3], q0, rot)
            t1 = time.perf_counter()
            new = dh.bake_ik(chain, frames[:, :3, 3], q0, orientations=rot, tol=TOL)
            t2 = time.perf_counter()
            old_m, new_m = measure(chain, q_old, frames, orient), measure(chain, new.q, frames, orient)
            rows.append((("position + orientation" if orient else "position"), start_name, (t1 - t0) / opts.frames,
                         (t2 - t1) / opts.frames, old_m, new_m, len(new.flips)))
            print(f"done: {rows[-1][0]}, from the {start_name}", file=sys.stderr, flush=True)
    print(f"IK bake, PUMA 560 with its joint limits, {opts.frames} frames of reachable targets")
    print(f"{'targets':24s} {'start':11s} | {'old ms/frame':>12s} {'new ms/frame':>12s} {'old/new':>7s} | "
          f"{'old reached':>11s} {'new reached':>11s} | {'old max err':>11s} {'new max err':>11s} | "
          f"{'old jumps':>9s} {'new flips':>9s}")
    for kind, start, t_old, t_new, (r_old, e_old, j_old), (r_new, e_new, j_new), flips in rows:
        print(f"{kind:24s} {start:11s} | {1e3 * t_old:12.3f} {1e3 * t_new:12.3f} {t_old / t_new:7.2f} | "
              f"{r_old:11.2%} {r_new:11.2%} | {e_old:11.1e} {e_new:11.1e} | {j_old:9d} {flips:9d}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
