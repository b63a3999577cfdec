import math

import numpy as np
import pytest

from trafficsmooth.sim.idm import (
    IDM_SETS,
    equilibrium_gap,
    idm_accel,
    idm_params,
    instability_boundary,
    partial_derivatives,
    string_stability,
)


def test_idm_accel_hand_computed():
    p = idm_params("authors")
    s_star = 2 + 20 * 1.0 + 20 * (20 - 18) / (2 * math.sqrt(1.3 * 2.0))
    expected = 1.3 * (1 - (20 / 45) ** 4 - (s_star / 30) ** 2)
    assert idm_accel(20.0, 18.0, 30.0, p) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(-0.4604, abs=1e-3)


def test_idm_free_road_and_no_negative_interaction():
    p = idm_params("authors")
    # a fast-moving leader far ahead: s* clipped at s0 + vT, nearly free acceleration
    assert idm_accel(0.0, 30.0, 1e6, p) == pytest.approx(1.3, rel=1e-6)


@pytest.mark.parametrize("name", sorted(IDM_SETS))
@pytest.mark.parametrize("v", [5.0, 18.0, 30.0])
def test_equilibrium_gap_has_zero_acceleration(name, v):
    p = idm_params(name)
    assert idm_accel(v, v, equilibrium_gap(v, p), p) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("name", sorted(IDM_SETS))
def test_partial_derivatives_match_finite_differences(name):
    p = idm_params(name)
    v, h = 15.0, 1e-5
    s = equilibrium_gap(v, p)

    def f(gap, dv, speed):  # dv = v_lead - v
        return idm_accel(speed, speed + dv, gap, p)

    f_s, f_dv, f_v = partial_derivatives(v, p)
    assert f_s == pytest.approx((f(s + h, 0, v) - f(s - h, 0, v)) / (2 * h), rel=1e-6)
    assert f_dv == pytest.approx((f(s, h, v) - f(s, -h, v)) / (2 * h), rel=1e-6)
    # f_v at fixed gap and fixed dv = 0 (leader speed moves with v)
    assert f_v == pytest.approx((f(s, 0, v + h) - f(s, 0, v - h)) / (2 * h), rel=1e-6)


def test_authors_set_is_unstable_below_27_1():
    boundary = instability_boundary(idm_params("authors"))
    assert boundary == pytest.approx(27.1, abs=0.3)
    p = idm_params("authors")
    assert string_stability(boundary - 1, p) < 0 < string_stability(boundary + 1, p)


def test_paper18_set_is_unstable_below_18():
    p = idm_params("paper18")
    assert instability_boundary(p) == pytest.approx(18.0, abs=0.5)
    assert p.v0 > 36.0  # humans keep up with the fastest drive


def test_unknown_set_names_the_choices():
    with pytest.raises(ValueError, match="authors"):
        idm_params("nope")


def test_vectorised_over_arrays():
    p = idm_params("authors")
    v = np.linspace(1, 30, 7)
    assert idm_accel(v, v, equilibrium_gap(v, p), p).shape == (7,)


# --- the numba kernel's copies (trafficsmooth.rl.fast) against the one definition of each rule ----------------
# Simulator.step calls sim.idm.idm_accel, sim.safety.safe_speed and sim.safety.av_wrapped_accel; the kernel
# repeats each of them per vehicle. Without numba the kernel's functions are plain Python, and still checked.

N_DRAWS = 4000
AGREE = dict(rtol=1e-12, atol=1e-12)


def random_states(seed: int, v_max: float, n: int = N_DRAWS):
    """Speeds up to ``v_max`` (some 0), leader speeds, and space gaps from 1e-6 m (near zero) to 400 m."""
    rng = np.random.default_rng(seed)
    v = rng.uniform(0.0, v_max, n)
    v[: n // 20] = 0.0
    v_lead = rng.uniform(0.0, v_max, n)
    gap = np.concatenate([10.0 ** rng.uniform(-6, 0, n // 4), rng.uniform(0.0, 5.0, n // 4),
                          rng.uniform(0.0, 400.0, n - 2 * (n // 4))])
    gap[gap == 0.0] = 1e-6
    return v, v_lead, rng.permutation(gap)


@pytest.mark.parametrize("name", sorted(IDM_SETS))
def test_kernel_idm_agrees_with_the_reference(name):
    from trafficsmooth.rl import fast
    from trafficsmooth.sim.idm import free_road_term

    p = IDM_SETS[name]
    v, v_lead, gap = random_states(11, 1.5 * p.v0)  # v up to 1.5 v0: beyond the desired speed
    assert (v > p.v0).any() and (gap < 1e-3).any()
    ref = idm_accel(v, v_lead, gap, p)
    free_road = free_road_term(v, p)  # the kernel gets it from numpy, as PlatoonBatch passes it
    coeffs = fast.idm_array(p)
    kernel = np.array([fast.idm_accel(v[i], v_lead[i], gap[i], free_road[i], coeffs) for i in range(len(v))])
    np.testing.assert_allclose(kernel, ref, **AGREE)
    # the textbook form of the module docstring, to rounding
    s_star = p.s0 + np.maximum(0.0, v * p.T + v * (v - v_lead) / (2.0 * np.sqrt(p.a * p.b)))
    textbook = p.a * (1.0 - (v / p.v0) ** p.delta - (s_star / gap) ** 2)
    np.testing.assert_allclose(ref, textbook, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("g, tau", [(120.0, 6.0), (60.0, 3.0), (240.0, 9.0)])
def test_kernel_gap_rules_agree_with_the_reference(g, tau):
    from trafficsmooth.rl import fast
    from trafficsmooth.sim.safety import GapClosing, failsafe_threshold, gap_closing_threshold

    c = fast.constants_array()
    c[fast.C_CLOSE_MIN], c[fast.C_CLOSE_TIME] = g, tau  # as PlatoonBatch sets them at each reset
    v, v_lead, _ = random_states(12, 45.0)
    h_max = np.array([fast.gap_closing_threshold(x, c) for x in v])
    np.testing.assert_allclose(h_max, gap_closing_threshold(v, GapClosing(min_gap=g, time_gap=tau)), **AGREE)
    h_min = np.array([fast.failsafe_threshold(v[i], v_lead[i], c) for i in range(len(v))])
    np.testing.assert_allclose(h_min, failsafe_threshold(v, v_lead), **AGREE)


@pytest.mark.parametrize("gap_closing_accel", [1.5, 1.0])
def test_kernel_av_wrapper_agrees_with_the_reference(gap_closing_accel):
    from trafficsmooth.rl import fast
    from trafficsmooth.sim.safety import GapClosing, av_wrapped_accel

    c = fast.constants_array()
    v, v_lead, gap = random_states(13, 40.0)
    a_cmd = np.random.default_rng(14).uniform(-6.0, 4.0, len(v))
    ref = av_wrapped_accel(a_cmd, v, v_lead, gap, GapClosing(accel=gap_closing_accel))
    kernel = np.array([fast.av_wrapped_accel(a_cmd[i], v[i], v_lead[i], gap[i], gap_closing_accel, c)
                       for i in range(len(v))])
    np.testing.assert_allclose(kernel, ref, **AGREE)


@pytest.mark.parametrize("dt", [0.1, 0.05])
def test_kernel_safe_speed_agrees_with_the_reference(dt):
    from trafficsmooth.rl import fast
    from trafficsmooth.sim.safety import HARD_MIN_GAP, MIN_SAFE_GAP, safe_speed

    c = fast.constants_array()
    v, v_lead, gap = random_states(15, 45.0)
    assert (gap < HARD_MIN_GAP).any() and ((gap > HARD_MIN_GAP) & (gap < MIN_SAFE_GAP)).any()
    kernel = np.array([fast.safe_speed(gap[i], v[i], v_lead[i], dt, c) for i in range(len(v))])
    np.testing.assert_allclose(kernel, safe_speed(gap, v, v_lead, dt), **AGREE)
