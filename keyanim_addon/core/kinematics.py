"""Denavit-Hartenberg kinematic chains: forward kinematics over many poses, damped least-squares IK.

Joint i carries the constant construction values θ_i, d_i, a_i, α_i and one joint variable q_i:
a revolute joint turns by θ_i + q_i, a prismatic one slides by d_i + q_i, so q = 0 is the rest pose.
Frame i is F_i = F_{i-1} · Rot_z(θ_i) · Trans_z(d_i) · Trans_x(a_i) · Rot_x(α_i), F_0 the base.

For a Blender armature, `bone_layout` gives one bone per joint whose pose is a single rotation (or a
single translation) about one of its own axes by q_i, and the constant offset E_i with
F_i(q) = bone_pose_i(q) · E_i, so that keyed joint values reproduce the chain exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

REVOLUTE, PRISMATIC = "REVOLUTE", "PRISMATIC"
KINDS = (REVOLUTE, PRISMATIC)
_EPS = 1e-9


@dataclass(frozen=True)
class DHChain:
    """A serial chain: per joint its kind, θ, d, a, α and the lower/upper limit of its variable q."""

    kinds: tuple[str, ...]
    theta: np.ndarray
    d: np.ndarray
    a: np.ndarray
    alpha: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.kinds)
        if n == 0:
            raise ValueError("a DH chain needs at least one joint")
        bad = [k for k in self.kinds if k not in KINDS]
        if bad:
            raise ValueError(f"joint kinds must be {KINDS}, got {bad}")
        for name in ("theta", "d", "a", "alpha", "lower", "upper"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (n,):
                raise ValueError(f"{name} needs one value per joint ({n}), got shape {value.shape}")
            object.__setattr__(self, name, value)
        for name in ("theta", "d", "a", "alpha"):
            if not np.isfinite(getattr(self, name)).all():
                raise ValueError(f"{name} must be finite")
        if np.isnan(self.lower).any() or np.isnan(self.upper).any() or (self.lower > self.upper).any():
            raise ValueError("joint limits need lower <= upper (use ±inf for none)")
        if not ((self.lower <= 0) & (self.upper >= 0)).all():
            raise ValueError("joint limits must contain q = 0 (the rest pose)")

    @property
    def n(self) -> int:
        return len(self.kinds)

    @property
    def revolute(self) -> np.ndarray:
        return np.array([k == REVOLUTE for k in self.kinds])

    @property
    def reach(self) -> float:
        """Length scale of the chain: sum of |a| and |d| at rest (at least 1e-9)."""
        return float(max(np.abs(self.a).sum() + np.abs(self.d).sum(), _EPS))

    @classmethod
    def from_rows(cls, rows: Sequence[dict]) -> "DHChain":
        """A chain from dicts with kind, theta, d, a, alpha and optional min, max (q limits)."""
        if not rows:
            raise ValueError("a DH chain needs at least one joint")
        try:
            get = lambda key, default=0.0: [float(r.get(key, default)) for r in rows]  # noqa: E731
            kinds = tuple(str(r.get("kind", REVOLUTE)).upper() for r in rows)
            return cls(kinds, get("theta"), get("d"), get("a"), get("alpha"),
                       get("min", -np.inf), get("max", np.inf))
        except (TypeError, AttributeError) as exc:
            raise ValueError(f"bad DH row: {exc}") from exc

    def to_rows(self) -> list[dict]:
        """Inverse of from_rows (infinite limits left out)."""
        rows = []
        for i, kind in enumerate(self.kinds):
            row = {"kind": kind, "theta": float(self.theta[i]), "d": float(self.d[i]),
                   "a": float(self.a[i]), "alpha": float(self.alpha[i])}
            if np.isfinite(self.lower[i]):
                row["min"] = float(self.lower[i])
            if np.isfinite(self.upper[i]):
                row["max"] = float(self.upper[i])
            rows.append(row)
        return rows

    def joint_values(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """θ and d of every joint for joint variables q (..., n)."""
        q = self.check_q(q)
        rev = self.revolute
        return self.theta + np.where(rev, q, 0.0), self.d + np.where(rev, 0.0, q)

    def check_q(self, q: np.ndarray) -> np.ndarray:
        """q as a float array (..., n); ValueError if its last axis is not n or it is not finite."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim == 0 or q.shape[-1] != self.n:
            raise ValueError(f"joint values need a last axis of {self.n}, got shape {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError("joint values must be finite")
        return q


def dh_matrix(theta: np.ndarray, d: np.ndarray, a: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Rot_z(θ)·Trans_z(d)·Trans_x(a)·Rot_x(α), broadcast over the inputs: (..., 4, 4)."""
    theta, d, a, alpha = (np.asarray(x, dtype=np.float64) for x in (theta, d, a, alpha))
    ct, st, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    m = np.zeros(np.broadcast_shapes(theta.shape, d.shape, a.shape, alpha.shape) + (4, 4))
    m[..., 0, 0], m[..., 0, 1], m[..., 0, 2], m[..., 0, 3] = ct, -st * ca, st * sa, a * ct
    m[..., 1, 0], m[..., 1, 1], m[..., 1, 2], m[..., 1, 3] = st, ct * ca, -ct * sa, a * st
    m[..., 2, 1], m[..., 2, 2], m[..., 2, 3] = sa, ca, d
    m[..., 3, 3] = 1.0
    return m


def forward(chain: DHChain, q: np.ndarray, base: Optional[np.ndarray] = None) -> np.ndarray:
    """Frames F_0..F_n for joint values q (..., n): (..., n+1, 4, 4), F_0 = base (default identity)."""
    theta, d = chain.joint_values(q)
    local = dh_matrix(theta, d, chain.a, chain.alpha)
    frames = np.empty(local.shape[:-3] + (chain.n + 1, 4, 4))
    frames[..., 0, :, :] = np.eye(4) if base is None else _check_matrix(base)
    for i in range(chain.n):
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ local[..., i, :, :]
    return frames


def end_position(chain: DHChain, q: np.ndarray, base: Optional[np.ndarray] = None) -> np.ndarray:
    """Origin of the last frame F_n for joint values q (..., n): (..., 3)."""
    return forward(chain, q, base)[..., -1, :3, 3]


def jacobian(chain: DHChain, q: np.ndarray, base: Optional[np.ndarray] = None) -> np.ndarray:
    """Position Jacobian ∂p_n/∂q (..., 3, n): z_{i-1} × (p_n - p_{i-1}) (revolute) or z_{i-1} (prismatic)."""
    frames = forward(chain, q, base)
    z = frames[..., :-1, :3, 2]
    lever = frames[..., -1:, :3, 3] - frames[..., :-1, :3, 3]
    columns = np.where(chain.revolute[:, None], np.cross(z, lever), z)
    return np.swapaxes(columns, -1, -2)


@dataclass(frozen=True)
class IKResult:
    """Joint values per target, remaining distance to each target, which reached it, iterations used."""

    q: np.ndarray
    error: np.ndarray
    reached: np.ndarray
    iterations: np.ndarray


def _check_targets(targets: np.ndarray) -> np.ndarray:
    t = np.asarray(targets, dtype=np.float64)
    if t.ndim == 1:
        t = t[None]
    if t.ndim != 2 or t.shape[1] != 3 or len(t) == 0:
        raise ValueError(f"targets must be (N, 3) positions, got shape {np.shape(targets)}")
    if not np.isfinite(t).all():
        raise ValueError("targets must be finite")
    return t


def _check_matrix(m: np.ndarray) -> np.ndarray:
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4) or not np.isfinite(m).all():
        raise ValueError(f"base must be a finite 4x4 matrix, got shape {m.shape}")
    return m


def solve_ik(chain: DHChain, targets: np.ndarray, q0: Optional[np.ndarray] = None, *, damping: float = 0.05,
             tol: float = 1e-6, max_iter: int = 300, max_step: float = 0.25, restarts: int = 2,
             base: Optional[np.ndarray] = None) -> IKResult:
    """Joint values putting the end of the chain on each target (N, 3), all targets at once.

    Damped least squares Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e, each step scaled to at most max_step (radians, or
    max_step · reach for prismatic joints) and clamped to the joint limits. λ starts at damping · reach
    and adapts per target (Levenberg-Marquardt): halved after a step that brings the end closer, the
    step refused and λ quadrupled otherwise. A target counts as reached when the remaining distance is
    at most tol · reach; the others keep the closest pose found. Joints at a limit that the step would
    push further are left out of that step (active set). A target left unreached (for instance from a
    singular start such as the stretched rest pose) is tried again up to `restarts` times from nudged
    starts, keeping the closest result.
    """
    t = _check_targets(targets)
    if not (damping > 0 and tol > 0 and max_iter >= 1 and max_step > 0):
        raise ValueError("damping, tol and max_step must be positive, max_iter at least 1")
    if restarts < 0:
        raise ValueError("restarts must not be negative")
    reach = chain.reach
    q = np.zeros((len(t), chain.n)) if q0 is None else np.broadcast_to(chain.check_q(q0), (len(t), chain.n)).copy()
    q = np.clip(q, chain.lower, chain.upper)
    q, err, iterations = _dls(chain, t, q, damping, tol, max_iter, max_step, base)
    unit = np.where(chain.revolute, 1.0, 0.1 * reach)
    for k in range(int(restarts)):
        idx = np.flatnonzero(err > tol * reach)
        if len(idx) == 0:
            break
        nudge = 0.3 * (k + 1) * unit * np.where(np.arange(chain.n) % 2 == k % 2, 1.0, -1.0)
        start = np.clip(q[idx] + nudge, chain.lower, chain.upper)
        q2, err2, it2 = _dls(chain, t[idx], start, damping, tol, max_iter, max_step, base)
        iterations[idx] += it2
        better = err2 < err[idx]
        q[idx[better]], err[idx[better]] = q2[better], err2[better]
    return IKResult(q, err, err <= tol * reach, iterations)


def _dls(chain: DHChain, t: np.ndarray, q: np.ndarray, damping: float, tol: float, max_iter: int, max_step: float,
         base: Optional[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Levenberg-Marquardt iteration of solve_ik from starts q: final q, distances, iterations."""
    reach = chain.reach
    lam = np.full(len(t), damping * reach)
    lam_min, lam_max = 1e-6 * damping * reach, 1e6 * reach
    step_scale = np.where(chain.revolute, 1.0, reach) * max_step
    iterations = np.zeros(len(t), dtype=np.int64)
    frames = forward(chain, q, base)
    err = np.linalg.norm(t - frames[:, -1, :3, 3], axis=1)
    active = err > tol * reach
    for _ in range(int(max_iter)):
        idx = np.flatnonzero(active)
        if len(idx) == 0:
            break
        f = frames[idx]
        e = t[idx] - f[:, -1, :3, 3]
        z = f[:, :-1, :3, 2]
        lever = f[:, -1:, :3, 3] - f[:, :-1, :3, 3]
        jac = np.swapaxes(np.where(chain.revolute[:, None], np.cross(z, lever), z), 1, 2)
        dq = _dls_step(jac, e, lam[idx])
        blocked = ((q[idx] <= chain.lower) & (dq < 0)) | ((q[idx] >= chain.upper) & (dq > 0))
        if blocked.any():
            dq = _dls_step(jac * ~blocked[:, None, :], e, lam[idx])
        ratio = np.max(np.abs(dq) / step_scale, axis=1, keepdims=True)
        new_q = np.clip(q[idx] + dq / np.maximum(ratio, 1.0), chain.lower, chain.upper)
        new_frames = forward(chain, new_q, base)
        new_err = np.linalg.norm(t[idx] - new_frames[:, -1, :3, 3], axis=1)
        better = new_err < err[idx]
        crawling = better & (err[idx] - new_err < 1e-3 * tol * reach)
        take = idx[better]
        q[take], frames[take], err[take] = new_q[better], new_frames[better], new_err[better]
        lam[idx] = np.where(better, np.maximum(lam[idx] * 0.5, lam_min), lam[idx] * 4.0)
        iterations[idx] += 1
        active[idx] = (err[idx] > tol * reach) & (lam[idx] < lam_max) & ~crawling
    return q, err, iterations


def _dls_step(jac: np.ndarray, e: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """Jᵀ (J Jᵀ + λ² I)⁻¹ e for stacks of Jacobians (N, 3, n), errors (N, 3) and dampings (N,)."""
    a = jac @ np.swapaxes(jac, 1, 2) + (lam ** 2)[:, None, None] * np.eye(3)
    return (np.swapaxes(jac, 1, 2) @ np.linalg.solve(a, e[:, :, None]))[:, :, 0]


def bake_ik(chain: DHChain, targets: np.ndarray, q0: Optional[np.ndarray] = None, **options) -> IKResult:
    """solve_ik for a sequence of targets (frames), each warm-started from the previous solution."""
    t = _check_targets(targets)
    q = np.zeros(chain.n) if q0 is None else chain.check_q(q0)
    results = []
    for target in t:
        res = solve_ik(chain, target[None], q, **options)
        q = res.q[0]
        results.append(res)
    return IKResult(np.concatenate([r.q for r in results]), np.concatenate([r.error for r in results]),
                    np.concatenate([r.reached for r in results]), np.concatenate([r.iterations for r in results]))


@dataclass(frozen=True)
class BoneLayout:
    """Bones for a chain: rest matrices (n, 4, 4) with Y along the bone, lengths (n,), the pose axis index
    (1 = Y, 2 = Z) and its sign per bone, and the offsets E (n, 4, 4) with F_i(q) = pose_i(q) · E_i."""

    matrices: np.ndarray
    lengths: np.ndarray
    axis: np.ndarray
    sign: np.ndarray
    offsets: np.ndarray


def bone_layout(chain: DHChain, display_length: Optional[float] = None) -> BoneLayout:
    """One bone per joint, its head on the joint axis z_{i-1}, pointing along a_i (else along d_i).

    A joint without length (a_i = d_i = 0) gets a bone of display_length (default 0.1 · reach) along x_i.
    """
    rest = forward(chain, np.zeros(chain.n))
    short = 0.1 * chain.reach if display_length is None else float(display_length)
    if not short > 0:
        raise ValueError("display_length must be positive")
    n = chain.n
    matrices, offsets = np.empty((n, 4, 4)), np.empty((n, 4, 4))
    lengths, axis, sign = np.empty(n), np.empty(n, dtype=np.int64), np.empty(n)
    for i in range(n):
        a, d = chain.a[i], chain.d[i]
        x_dir, z_dir = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
        if abs(a) > _EPS * chain.reach:
            c, y_axis, z_axis, length = d, np.sign(a) * x_dir, z_dir, abs(a)
        elif abs(d) > _EPS * chain.reach:
            c, y_axis, z_axis, length = 0.0, np.sign(d) * z_dir, x_dir, abs(d)
        else:
            c, y_axis, z_axis, length = 0.0, x_dir, z_dir, short
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2] = np.cross(y_axis, z_axis), y_axis, z_axis
        joint = rest[i] @ dh_matrix(chain.theta[i], c, 0.0, 0.0)
        matrices[i] = joint @ m
        offsets[i] = np.linalg.inv(matrices[i]) @ rest[i + 1]
        u = m[:3, :3].T @ z_dir
        axis[i] = int(np.argmax(np.abs(u)))
        sign[i] = np.sign(u[axis[i]])
        lengths[i] = length
    return BoneLayout(matrices, lengths, axis, sign, offsets)


def joint_keys(frames: np.ndarray, q: np.ndarray, tol: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Key frames, values and slopes (per frame) for joint values q (F, n) sampled at frames (F,).

    tol = 0: a key on every frame, slopes by second-order central differences. tol > 0: as few keys as
    keep the C1 cubic Hermite within tol (per joint, radians or length) of that every-frame curve.
    """
    frames = np.asarray(frames, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if frames.ndim != 1 or len(frames) < 2 or np.any(np.diff(frames) <= 0):
        raise ValueError("joint keys need at least two strictly increasing frames")
    if q.ndim != 2 or len(q) != len(frames) or not np.isfinite(q).all():
        raise ValueError(f"joint values must be finite, one row per frame ({len(frames)})")
    if not (tol >= 0 and np.isfinite(tol)):
        raise ValueError("tol must be zero or positive")
    slopes = np.gradient(q, frames, axis=0, edge_order=2 if len(frames) > 2 else 1)
    if tol == 0:
        return frames, q, slopes
    from .hermite_fit import fit_hermite, hermite_eval

    def every_frame(t: np.ndarray) -> np.ndarray:
        return hermite_eval(t, frames, q, slopes)

    return fit_hermite(every_frame, frames[0], frames[-1], tol, initial=frames[::8])
