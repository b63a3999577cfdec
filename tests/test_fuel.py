import pytest

from trafficsmooth.sim.fuel import load_fuel_model, mpg

# Coefficients copied by hand from ../shared/reference/rav4_2019_fuel_model.json
C0, C1, C3 = 0.14631964767035743, 0.012179045946260292, 2.7432588728174234e-05
P0, P1, P2 = 0.04553801347643801, 0.047436831067050676, 0.0018022443124799303
Q1, BETA0, GPH = 0.02609037187916979, 0.013111753095302022, 1.268


def test_cruise_at_10_ms():
    fc = C0 + C1 * 10 + C3 * 1000
    assert load_fuel_model().grams_per_second(10.0, 0.0) == pytest.approx(fc, rel=1e-12)
    assert load_fuel_model().gallons_per_hour(10.0, 0.0) == pytest.approx(fc * GPH, rel=1e-12)


def test_packaged_coefficients_are_the_shared_reference():
    """The copy shipped in the package against ../shared/reference (skipped where that folder is absent)."""
    import json

    from trafficsmooth.common.paths import REPO_ROOT
    from trafficsmooth.sim.fuel import MODEL_FILE

    ref = REPO_ROOT.parent / "shared" / "reference" / "rav4_2019_fuel_model.json"
    if not ref.is_file():
        pytest.skip(f"no reference at {ref}")
    shared, packaged = json.loads(ref.read_text()), json.loads(MODEL_FILE.read_text())
    assert packaged["coefficients"] == shared["coefficients"]
    assert packaged["gal_per_hour_per_gram_per_s"] == shared["gal_per_hour_per_gram_per_s"]


def test_accelerating_at_20_ms():
    fc = C0 + C1 * 20 + C3 * 8000 + 1.0 * (P0 + P1 * 20 + P2 * 400) + 1.0 * (Q1 * 20)
    assert load_fuel_model().grams_per_second(20.0, 1.0) == pytest.approx(fc, rel=1e-12)


def test_braking_is_floored_at_beta0_below_vc_and_zero_above():
    m = load_fuel_model()
    assert m.grams_per_second(3.0, -2.0) == pytest.approx(BETA0)  # raw value is negative
    assert m.grams_per_second(20.0, -3.0) == 0.0  # above vc = 5.98 m/s, the floor is 0
    assert m.grams_per_second(0.0, 0.0) == pytest.approx(max(C0, BETA0))


def test_mpg_units():
    assert mpg(1609.344, 1.0) == pytest.approx(1.0)
    assert mpg(1.0, 0.0) == float("inf")
