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
