"""fit_hermite against closed forms, evaluated independently with scipy's CubicHermiteSpline."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicHermiteSpline

from keyanim_addon.core.common.hermite_fit import fit_hermite


def _vec(t: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(t), np.cos(3 * t), 0.1 * t * t], axis=1)


def _dvec(t: np.ndarray) -> np.ndarray:
    return np.stack([np.cos(t), -3 * np.sin(3 * t), 0.2 * t], axis=1)


def _max_err(tk: np.ndarray, vk: np.ndarray, sk: np.ndarray, f, t0: float, t1: float) -> np.ndarray:
    """Max |fit - f| per channel on 200,001 points, evaluated by scipy (not by our evaluator)."""
    t = np.linspace(t0, t1, 200_001)
    spline = CubicHermiteSpline(tk, vk, sk, axis=0)
    return np.abs(spline(t) - f(t)).max(axis=0)


def test_vector_fit_meets_tol_on_dense_grid() -> None:
    tk, vk, sk = fit_hermite(_vec, 0.0, 10.0, 1e-5, df=_dvec)
    err = _max_err(tk, vk, sk, _vec, 0.0, 10.0)
    # Measured: max error 9.65e-6 with 115 knots (checked on 24 samples per interval at 0.99 tol).
    assert vk.shape == sk.shape == (len(tk), 3)
    assert err.max() <= 1.0e-5, err
    assert len(tk) < 200


def test_knot_count_follows_fourth_order_convergence() -> None:
    """Hermite with exact slopes has error O(h^4): 10x tighter tol needs about 10^(1/4) = 1.78x knots."""
    k5 = len(fit_hermite(_vec, 0.0, 10.0, 1e-5, df=_dvec)[0])
    k7 = len(fit_hermite(_vec, 0.0, 10.0, 1e-7, df=_dvec)[0])
    ratio = (k7 / k5) ** 0.5  # two decades
    assert 1.4 < ratio < 2.2, (k5, k7)


def test_numerical_slopes_match_analytic() -> None:
    tk, vk, sk = fit_hermite(_vec, 0.0, 10.0, 1e-5)
    err = np.abs(sk - _dvec(tk)).max()
    assert err < 1e-8, err  # measured about 5e-11
    assert _max_err(tk, vk, sk, _vec, 0.0, 10.0).max() <= 1.0e-5


def test_cubic_is_reproduced_with_two_knots() -> None:
    f = lambda t: 2 * t**3 - t**2 + 0.5 * t - 1  # noqa: E731
    tk, vk, sk = fit_hermite(f, -1.0, 2.0, 1e-9)  # numerical slopes: round-off ~1e-11
    assert tk.tolist() == [-1.0, 2.0]
    assert vk.shape == (2,)
    assert _max_err(tk, vk, sk, f, -1.0, 2.0) < 1e-9


def test_required_knots_and_kink_at_required_knot() -> None:
    """f is C1 but its second derivative jumps at t=3: that knot is required and kept."""
    f = lambda t: np.where(t < 3, (t - 3) ** 2, -((t - 3) ** 2))  # noqa: E731
    tk, vk, sk = fit_hermite(f, 0.0, 6.0, 1e-6, knots=[3.0, 4.5, 99.0])
    assert 3.0 in tk and 4.5 in tk and 99.0 not in tk
    assert abs(sk[tk == 3.0][0]) < 1e-7  # one-sided stencils averaged: exact slope 0
    assert _max_err(tk, vk, sk, f, 0.0, 6.0) < 1.0e-6
    assert len(tk) <= 5  # both sides are quadratics: only t0, 3, 4.5, t1 are needed


def test_tol_per_channel() -> None:
    tol = np.array([1e-3, 1e-6, 1e-4])
    tk, vk, sk = fit_hermite(_vec, 0.0, 10.0, tol, df=_dvec)
    assert np.all(_max_err(tk, vk, sk, _vec, 0.0, 10.0) <= tol)


def test_prune_removes_unneeded_initial_knots() -> None:
    f = lambda t: 3 * t**3  # noqa: E731
    tk, _, _ = fit_hermite(f, 0.0, 1.0, 1e-9, initial=np.linspace(0, 1, 17))
    assert len(tk) == 2


@pytest.mark.parametrize("args, kw, reason", [
    ((1.0, 1.0, 1e-3), {}, "t0 < t1"),
    ((0.0, 1.0, 0.0), {}, "tol"),
    ((0.0, 1.0, np.nan), {}, "tol"),
    ((0.0, 1.0, 1e-14), {"max_knots": 4}, "at most 4 knots"),
])
def test_bad_input(args, kw, reason) -> None:
    with pytest.raises(ValueError, match=reason):
        fit_hermite(np.sin, *args, **kw)


def test_nan_from_f_is_rejected() -> None:
    with pytest.raises(ValueError, match="NaN"):
        fit_hermite(lambda t: np.log(t - 0.5), 0.0, 1.0, 1e-3)


def test_numerical_slopes_on_a_long_span() -> None:
    """The finite-difference step follows the local knot spacing, not the span: as few knots as exact slopes."""
    tk, vk, sk = fit_hermite(np.sin, 0.0, 500.0, 1e-5)
    tk_exact = fit_hermite(np.sin, 0.0, 500.0, 1e-5, df=np.cos)[0]
    assert len(tk) <= 1.02 * len(tk_exact), (len(tk), len(tk_exact))
    t = np.linspace(0.0, 500.0, 1_000_001)
    err = np.abs(CubicHermiteSpline(tk, vk, sk)(t) - np.sin(t)).max()
    assert err <= 1e-5, err  # measured 9.66e-6 with 1,968 knots (numeric and exact slopes alike)
