"""Particles with masses and charges: Kepler orbits (gravitation, opposite charges, a fixed charge) against
the period and energy of the closed form, projectile apexes (gravity, with an electric field, with linear drag),
the chunked pair sums against a direct double loop, and the budgets refused before allocating."""

from __future__ import annotations

import math

import numpy as np
import pytest

from keyanim_addon.core.dynamics import fields


def orbit_start(a: float, e: float, mu: float) -> tuple[float, float, float]:
    """Apoapsis distance, speed there, and the period of a Kepler ellipse of semi-major axis a, eccentricity e."""
    return a * (1 + e), math.sqrt(mu / a * (1 - e) / (1 + e)), 2 * math.pi * math.sqrt(a ** 3 / mu)


def periapsis_times(times: np.ndarray, sep: np.ndarray) -> np.ndarray:
    """Times of the separation's minima, refined by the parabola through the three samples around each."""
    r = np.linalg.norm(sep, axis=1)
    i = np.flatnonzero((r[1:-1] < r[:-2]) & (r[1:-1] <= r[2:])) + 1
    h = times[1] - times[0]
    num = r[i - 1] - r[i + 1]
    den = 2 * (r[i - 1] - 2 * r[i] + r[i + 1])
    return times[i] + h * num / den


@pytest.mark.parametrize("kind", ["gravitation", "opposite charges", "fixed charge"])
def test_two_body_orbits_follow_keplers_period_and_energy(kind):
    a, e = 1.0, 0.5
    m = np.array([1.0, 0.25])
    if kind == "gravitation":
        big_g, k, q = 1.0, 0.0, np.zeros(2)
        mu = big_g * m.sum()
    else:
        big_g, k, q = 0.0, 1.0, np.array([1.0, -0.5])
        mu = k * abs(q[0] * q[1]) * m.sum() / m.prod()
    if kind == "fixed charge":
        m, q = m[1:], q[1:]
        mu = 0.5 / 0.25
    r_a, v_a, period = orbit_start(a, e, mu)
    if kind == "fixed charge":
        x0, v0 = np.array([[r_a, 0, 0]]), np.array([[0, v_a, 0]])
        force = fields.point_charges(q, [[0, 0, 0]], [1.0], k=1.0)
    else:
        # centre of mass at rest at the origin
        x0 = np.array([[-r_a * m[1] / m.sum(), 0, 0], [r_a * m[0] / m.sum(), 0, 0]])
        v0 = np.array([[0, -v_a * m[1] / m.sum(), 0], [0, v_a * m[0] / m.sum(), 0]])
        force = fields.pairwise(m, q, k=k, big_g=big_g)
    steps_per_orbit = 4000
    h = period / steps_per_orbit
    times, xs, vs = fields.verlet(force, x0, v0, m, h, 5 * steps_per_orbit)
    sep = xs[:, -1] - (xs[:, 0] if len(m) == 2 else 0.0)
    kinetic = 0.5 * np.einsum("n,tni,tni->t", m, vs, vs)
    reduced = m.prod() / m.sum() if len(m) == 2 else m[0]
    energy = kinetic - mu * reduced / np.linalg.norm(sep, axis=1)
    want_e = -mu * reduced / (2 * a)
    peri = periapsis_times(times, sep)
    err_t = np.abs(np.diff(peri) / period - 1).max()
    err_e = np.abs(energy / want_e - 1).max()
    drift = abs(energy[-1000:].mean() / energy[:1000].mean() - 1)
    print(f"{kind}: period error {err_t:.1e} over {len(peri) - 1} orbits, energy error {err_e:.1e} "
          f"(bounded, drift {drift:.1e}), first periapsis at {peri[0] / period:.6f} T (0.5 expected)")
    assert len(peri) == 5 and err_t < 1e-4 and err_e < 1e-4 and drift < 1e-6
    assert abs(peri[0] / period - 0.5) < 1e-4


def test_projectile_apex_is_the_closed_form_also_in_an_electric_field():
    v0, angle, g = 12.0, math.radians(55.0), 9.81
    mass, charge, e_up = np.array([2.0, 2.0]), np.array([0.0, 0.5]), 8.0
    force = fields.combine(fields.gravity(mass, (0, 0, -g)), fields.electric_field(charge, (0, 0, e_up)))
    vz = v0 * math.sin(angle)
    g_eff = np.array([g, g - 0.5 * e_up / 2.0])
    t_apex = vz / g_eff
    h = 1e-3
    v = np.array([[v0 * math.cos(angle), 0, vz]] * 2)
    times, xs, vs = fields.verlet(force, np.zeros((2, 3)), v, mass, h, 4000)
    for i in range(2):
        j = int(round(t_apex[i] / h))
        # Verlet is exact for a constant force: the sample nearest the apex is on the parabola
        z_want = vz * times[j] - 0.5 * g_eff[i] * times[j] ** 2
        apex = vz ** 2 / (2 * g_eff[i])
        print(f"charge {charge[i]}: apex {xs[:, i, 2].max():.9f} vs closed form {apex:.9f}, "
              f"sample error {abs(xs[j, i, 2] - z_want):.1e}")
        assert abs(xs[j, i, 2] - z_want) < 1e-9 and 0 <= apex - xs[:, i, 2].max() < 0.5 * g_eff[i] * h ** 2


def test_linear_drag_toward_the_wind_is_second_order():
    mass, b, g = 0.5, 0.4, 9.81
    wind = np.array([3.0, 0.0, 0.0])
    v0 = np.array([[2.0, 0.0, 10.0]])
    tau = mass / b

    def exact(t: np.ndarray) -> np.ndarray:
        vinf = wind + np.array([0, 0, -g * tau])
        return vinf * t[:, None] + tau * (v0 - vinf) * (1 - np.exp(-t / tau))[:, None]

    errs = []
    for h in (0.01, 0.005):
        times, xs, _ = fields.verlet(fields.gravity([mass], (0, 0, -g)), [[0, 0, 0]], v0, [mass], h,
                                     int(round(3 / h)), drag=b, wind=wind)
        errs.append(np.abs(xs[:, 0] - exact(times)).max())
    t_apex = tau * math.log(1 + v0[0, 2] / (g * tau))
    print(f"drag: max position error h=0.01 {errs[0]:.2e}, h=0.005 {errs[1]:.2e}, ratio {errs[0] / errs[1]:.2f}; "
          f"apex time closed form {t_apex:.4f} s")
    assert errs[1] < 1e-4 and 3.6 < errs[0] / errs[1] < 4.4


def test_chunked_pair_forces_match_a_direct_double_loop_and_repel_like_charges():
    rng = np.random.default_rng(1)
    n = 2000
    x = rng.normal(size=(n, 3))
    m = rng.uniform(0.5, 2.0, n)
    q = rng.choice([-1.0, 1.0], n) * rng.uniform(0.5, 1.5, n)
    small = fields.pairwise(m, q, k=2.0, big_g=0.5, softening=0.01, budget_bytes=32 * n * 7)(0.0, x)
    big = fields.pairwise(m, q, k=2.0, big_g=0.5, softening=0.01)(0.0, x)
    pick = rng.choice(n, 5, replace=False)
    ref = np.zeros((5, 3))
    for r, i in enumerate(pick):
        for j in range(n):
            if j != i:
                d = x[i] - x[j]
                ref[r] += (2.0 * q[i] * q[j] - 0.5 * m[i] * m[j]) * d / (d @ d + 1e-4) ** 1.5
    err = np.abs(big[pick] - ref).max() / np.abs(ref).max()
    print(f"2,000 particles: chunk of 7 rows vs 1,000 rows differ by {np.abs(small - big).max():.1e}, "
          f"vs double loop {err:.1e}; momentum sum {np.abs(big.sum(axis=0)).max():.1e}")
    assert np.abs(small - big).max() < 1e-9 and err < 1e-12 and np.abs(big.sum(axis=0)).max() < 1e-8
    two = fields.pairwise(np.ones(2), np.array([1.0, 1.0]), k=1.0)(0.0, np.array([[0.0, 0, 0], [1.0, 0, 0]]))
    assert two[0, 0] == pytest.approx(-1.0) and two[1, 0] == pytest.approx(1.0)


def test_energy_error_of_a_charged_cloud_is_second_order():
    rng = np.random.default_rng(4)
    n = 100
    x = rng.normal(size=(n, 3))
    m = np.ones(n)
    q = rng.choice([-1.0, 1.0], n)
    force = fields.combine(fields.pairwise(m, q, k=0.01, big_g=0.01, softening=0.1),
                           fields.point_charges(q, [[0, 0, 0]], [-2.0], k=0.01, softening=0.1))
    errs = []
    for h, steps in ((0.02, 500), (0.01, 1000)):
        times, xs, vs = fields.verlet(force, x, np.zeros((n, 3)), m, h, steps, every=steps // 10)
        r = np.linalg.norm(xs, axis=2)
        energy = np.array([0.5 * (vs[i] ** 2).sum() + fields.pair_energy(xs[i], m, q, 0.01, 0.01, 0.1)
                           - 0.02 * (q / np.sqrt(r[i] ** 2 + 0.01)).sum() for i in range(len(times))])
        errs.append(np.abs(energy - energy[0]).max() / np.abs(energy[0]))
    print(f"100 charged particles over 10 s: energy error h=0.02 {errs[0]:.1e}, h=0.01 {errs[1]:.1e}, "
          f"ratio {errs[0] / errs[1]:.2f} (4 expected)")
    assert errs[1] < 1e-3 and 3.2 < errs[0] / errs[1] < 4.8


def test_bad_input_and_budgets_are_refused_before_allocating():
    with pytest.raises(ValueError, match="positive"):
        fields.verlet(fields.gravity([0.0]), [[0, 0, 0]], [[0, 0, 0]], [0.0], 0.01, 10)
    with pytest.raises(ValueError, match="positive"):
        fields.verlet(fields.gravity([-1.0]), [[0, 0, 0]], [[0, 0, 0]], [-1.0], 0.01, 10)
    with pytest.raises(ValueError, match="MB"):
        fields.verlet(fields.gravity(np.ones(1000)), np.zeros((1000, 3)), np.zeros((1000, 3)), np.ones(1000),
                      0.01, 100_000)
    with pytest.raises(ValueError, match="pair interactions"):
        fields.verlet(fields.gravity(np.ones(2000)), np.zeros((2000, 3)), np.zeros((2000, 3)), np.ones(2000),
                      0.01, 1_000_000, every=10_000, pair_work=2000 ** 2)
    with pytest.raises(ValueError, match="budget"):
        fields.pair_chunk(3_000_000)
    with pytest.raises(ValueError, match="coincide"):
        fields.pairwise(np.ones(2), np.ones(2), k=1.0)(0.0, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        fields.point_charges(np.ones(1), [[0, 0, 0]], [math.inf])
