# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: kernelspec,-jupytext.text_representation.jupytext_version
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # The models inside the simulation: fuel consumption, human-driver and ACC string stability
#
# * `fuel_map`: fuel rate (gal/h) of the 2019 Toyota RAV4 polynomial model (§II-C, zero grade) over speed and
#   acceleration, with the feasible-acceleration limit a_max(v) = b1 exp(−b2 v) + b3 of the same model file and
#   the AV's action bounds [−3, 1.5] m/s².
# * `idm_string_stability`: the linear string-stability criterion f_v² − 2 f_v f_Δv − 2 f_s of the IDM at each
#   equilibrium speed, for our two parameter sets: "authors" (the authors' code) and "paper18" (adjusted so the
#   boundary is the paper's claimed 18 m/s, §II-D). Negative = string-unstable.
# * `acc_string_stability`: the same criterion for the adaptive cruise control's three gap laws
#   (`trafficsmooth.controllers.acc`, Xiao et al. 2017) over the time gap, with the ACC's gap settings.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/models_overview.ipynb output/notebooks/models_overview.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
fuel_model_file = None  # fuel model JSON; None: the packaged copy of rav4_2019_fuel_model.json
v_max = 35.0  # speed range of both plots (m/s)
accel_range = [-3.5, 3.0]  # acceleration range of the fuel map (m/s^2)
claimed_boundary = 18.0  # the paper's "unstable below 18 m/s" (m/s)

# %%
from pathlib import Path

from trafficsmooth.notebook import spec
from trafficsmooth.notebook.preamble import start


def _json_file(name, value, checked):
    if value is not None and not (isinstance(value, str) and Path(value).is_file()):
        raise spec.ParameterError(f"parameter {name!r} = {value!r} is not allowed: expected None or an existing "
                                  "JSON file")
    return value


def _range(name, value, checked):
    if not (isinstance(value, list | tuple) and len(value) == 2):
        raise spec.ParameterError(f"parameter {name!r} = {value!r} is not allowed: expected [min, max]")
    value = [spec.number(-10.0, 10.0)(f"{name}[{i}]", a, checked) for i, a in enumerate(value)]
    if value[0] >= value[1]:
        raise spec.ParameterError(f"parameter {name!r} = {value!r} is not allowed: min must be below max")
    return value


NB = start("models_overview", globals(), {
    "fuel_model_file": _json_file,
    "v_max": spec.number(1.0, 44.0),
    "accel_range": _range,
    "claimed_boundary": spec.number(0.0, "v_max"),
})

# %%
import json

import matplotlib.pyplot as plt
import numpy as np

from trafficsmooth.common import outputs
from trafficsmooth.controllers import acc
from trafficsmooth.data.drives import file_sha256
from trafficsmooth.sim.fuel import MODEL_FILE, load_fuel_model
from trafficsmooth.sim.idm import IDM_SETS, instability_boundary, string_stability
from trafficsmooth.viz import plots

FUEL_FILE = Path(fuel_model_file) if fuel_model_file is not None else MODEL_FILE
SPEC = json.loads(FUEL_FILE.read_text())
FUEL = load_fuel_model(FUEL_FILE)
FEASIBLE = SPEC.get("feasible_accel")
print(f"fuel model: {SPEC.get('name')} ({FUEL_FILE}); feasible acceleration: {FEASIBLE}")

# %% [markdown]
# ## Fuel map

# %%
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 2.7))
    cs = plots.fuel_map(ax, FUEL, v_max=v_max, a_range=tuple(accel_range), feasible=FEASIBLE)
    cb = fig.colorbar(cs, ax=ax)
    cb.set_label("Fuel rate (gal/h)")
    ax.set_title("2019 Toyota RAV4 fuel model (zero grade)")
    outputs.save_figure(fig, out_dir / "fuel_map",
                        NB.record(fuel_model=str(FUEL_FILE), fuel_model_sha256=file_sha256(FUEL_FILE),
                                  feasible_accel=FEASIBLE))
plt.show()

# %% [markdown]
# ## IDM string stability

# %%
v = np.linspace(0.5, v_max, 400)
curves = {name: string_stability(v, p) for name, p in IDM_SETS.items()}
bounds = {name: instability_boundary(p) for name, p in IDM_SETS.items()}
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 3.1))
    plots.string_stability_plot(ax, v, curves, bounds, claimed=claimed_boundary)
    ax.set_title("Linear string stability of the IDM")
    outputs.save_figure(fig, out_dir / "idm_string_stability",
                        NB.record(boundaries_m_s=bounds,
                                  idm_sets={k: vars(p) for k, p in IDM_SETS.items()}))
plt.show()
print({k: round(b, 2) for k, b in bounds.items()})

# %% [markdown]
# ## ACC string stability
#
# The ACC's gap laws a = k_Δv Δv + k_e (s − t_h v) are linear, so the criterion does not depend on the speed:
# k_e² t_h² + 2 k_e k_Δv t_h − 2 k_e, string-stable from t_h = (√(k_Δv² + 2 k_e) − k_Δv) / k_e.

# %%
t_gap = np.linspace(0.5, 3.5, 301)
laws = acc.acc_laws()
acc_curves = {name: acc.linear_law_stability(t_gap, k_dv, k_e) for name, (k_dv, k_e) in laws.items()}
acc_bounds = {name: acc.acc_stability_boundary(k_dv, k_e) for name, (k_dv, k_e) in laws.items()}
with plots.paper_style():
    fig, ax = plt.subplots(figsize=(plots.SINGLE_COLUMN, 3.1))
    plots.acc_stability_plot(ax, t_gap, acc_curves, acc_bounds, acc.TIME_GAP_SETTINGS)
    ax.set_title("Linear string stability of the ACC's gap laws")
    outputs.save_figure(fig, out_dir / "acc_string_stability",
                        NB.record(boundaries_s=acc_bounds, gap_settings_s=list(acc.TIME_GAP_SETTINGS),
                                  acc_parameters=vars(acc.ACC_PARAMS)))
plt.show()
print({k: round(b, 3) for k, b in acc_bounds.items()})
