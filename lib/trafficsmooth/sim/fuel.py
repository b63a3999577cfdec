"""The 2019 Toyota RAV4 polynomial fuel model (Lee et al. 2021 form, CIRCLES coefficients).

Fuel rate in g/s, with speed v (m/s), acceleration a (m/s^2) and grade θ (rad, 0 in this work)::

    fc = C0 + C1 v + C2 v^2 + C3 v^3 + p0 a + p1 a v + p2 a v^2 + q0 max(a,0)^2 + q1 max(a,0)^2 v
         + z0 θ + z1 θ v
    fc = max(fc, beta0)  if v <= vc  else  max(fc, 0)

and in gallons per hour ``fc * gal_per_hour_per_gram_per_s``. The coefficients are read once from
``../shared/reference/rav4_2019_fuel_model.json`` (a copy ships in this package, see
``fuel_model_rav4_2019.json``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

MODEL_FILE = Path(__file__).with_name("fuel_model_rav4_2019.json")
METERS_PER_MILE = 1609.344
SECONDS_PER_HOUR = 3600.0


@dataclass(frozen=True)
class FuelModel:
    """Coefficients of the polynomial fuel model; see the module docstring for the formula."""

    C0: float
    C1: float
    C2: float
    C3: float
    p0: float
    p1: float
    p2: float
    q0: float
    q1: float
    z0: float
    z1: float
    beta0: float
    vc: float
    gal_per_hour_per_gram_per_s: float

    def grams_per_second(self, v, a, grade=0.0):
        """Fuel rate (g/s) for arrays of speed (m/s) and acceleration (m/s^2)."""
        v = np.asarray(v, dtype=float)
        a = np.asarray(a, dtype=float)
        a_pos_sq = np.maximum(a, 0.0) ** 2
        fc = (self.C0 + v * (self.C1 + v * (self.C2 + v * self.C3))
              + a * (self.p0 + v * (self.p1 + v * self.p2))
              + a_pos_sq * (self.q0 + self.q1 * v)
              + grade * (self.z0 + self.z1 * v))
        floor = np.where(v <= self.vc, self.beta0, 0.0)
        return np.maximum(fc, floor)

    def gallons_per_hour(self, v, a, grade=0.0):
        """Fuel rate (gal/h) for arrays of speed (m/s) and acceleration (m/s^2)."""
        return self.grams_per_second(v, a, grade) * self.gal_per_hour_per_gram_per_s


@lru_cache(maxsize=4)
def load_fuel_model(path: str | Path = MODEL_FILE) -> FuelModel:
    """Read the model JSON (form and coefficients as in ``rav4_2019_fuel_model.json``)."""
    spec = json.loads(Path(path).read_text())
    try:
        coeffs = {k: float(spec["coefficients"][k]) for k in
                  ("C0", "C1", "C2", "C3", "p0", "p1", "p2", "q0", "q1", "z0", "z1", "beta0", "vc")}
        factor = float(spec["gal_per_hour_per_gram_per_s"])
    except KeyError as missing:
        raise ValueError(f"{path}: fuel model lacks coefficient {missing}") from None
    return FuelModel(**coeffs, gal_per_hour_per_gram_per_s=factor)


def mpg(distance_m: float, gallons: float) -> float:
    """Miles per gallon from a distance (m) and fuel (gal)."""
    return (distance_m / METERS_PER_MILE) / gallons if gallons > 0 else float("inf")
