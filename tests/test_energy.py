"""A zone pass's energy J = ½∫u² dt: the cubic's closed form against a numeric integral, and
the achieved one from a sampled speed; the largest speed error against a plan."""

from __future__ import annotations

import math
import random

from mainframe import energy

NS = 1_000_000_000


def test_the_closed_form_is_the_integral_of_half_u_squared():
    for a, b, t_s in [(-0.00055, 0.0157, 10.0), (0.002, -0.03, 6.5), (0.0, 0.05, 3.0)]:
        n = 100_000
        h = t_s / n
        numeric = sum(0.5 * (6 * a * (k + 0.5) * h + 2 * b) ** 2 * h for k in range(n))
        assert math.isclose(energy.planned(a, b, t_s), numeric, rel_tol=1e-6)
    a, t_s = 0.001, 8.0  # u(T) = 0 (b = −3aT): ALGORITHM.md's 6a²T³
    assert math.isclose(energy.planned(a, -3 * a * t_s, t_s), 6 * a * a * t_s ** 3)


def _sampled(a: float, b: float, c: float, t_s: float, noise: float,
             hz: float = 50.0) -> list[tuple[int, float]]:
    rng = random.Random(1)
    return [(int(k / hz * NS), 3 * a * (k / hz) ** 2 + 2 * b * (k / hz) + c
             + rng.gauss(0.0, noise)) for k in range(int(t_s * hz) + 1)]


def test_the_achieved_energy_of_a_followed_plan_is_the_planned_one():
    a, b, c, t_s = 0.0012, -0.012, 0.3, 10.0  # speeds up from 0.3 m/s, u from −0.024 m/s²
    speeds = _sampled(a, b, c, t_s + 2.0, noise=0.0)
    got, u_max = energy.achieved(speeds, int(0.5 * NS), int(t_s * NS))
    want = energy.planned(a, b, t_s) - energy.planned(a, b, 0.5)
    assert math.isclose(got, want, rel_tol=0.02), (got, want)
    assert math.isclose(u_max, 6 * a * t_s + 2 * b, rel_tol=0.02)  # u at the end: 0.048
    # a few mm/s of noise on every sample: still within 10 %
    noisy, _ = energy.achieved(_sampled(a, b, c, t_s + 2.0, noise=0.003), int(0.5 * NS),
                               int(t_s * NS))
    assert abs(noisy - want) < 0.1 * want, (noisy, want)


def test_the_speed_error_is_against_the_plan_at_the_same_instant():
    a, b, c = 0.0012, -0.012, 0.3
    speeds = _sampled(a, b, c, 10.0, noise=0.0)
    assert energy.speed_error_max(speeds, 0, a, b, c, NS, 9 * NS) < 1e-3
    late = [(t + int(0.5 * NS), v) for t, v in speeds]  # the same speeds half a second late
    err = energy.speed_error_max(late, 0, a, b, c, 2 * NS, 9 * NS)
    assert 0.005 < err < 0.02  # |dv/dt| · 0.5 s at most
    assert energy.speed_error_max([], 0, a, b, c, 0, NS) is None
