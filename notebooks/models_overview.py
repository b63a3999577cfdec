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
# # The models inside the simulation: fuel consumption and human-driver string stability
#
# * `fuel_map`: fuel rate (gal/h) of the 2019 Toyota RAV4 polynomial model (§II-C, zero grade) over speed and
#   acceleration, with the feasible-acceleration limit a_max(v) = b1 exp(−b2 v) + b3 of the same model file and
#   the AV's action bounds [−3, 1.5] m/s².
# * `idm_string_stability`: the linear string-stability criterion f_v² − 2 f_v f_Δv − 2 f_s of the IDM at each
#   equilibrium speed, for our two parameter sets: "authors" (the authors' code) and "paper18" (adjusted so the
#   boundary is the paper's claimed 18 m/s, §II-D). Negative = string-unstable.
#
# Run it from the repository root with `make figures`, or alone with
# `.venv/bin/python -m papermill -k python3 notebooks/models_overview.ipynb output/notebooks/models_overview.ipynb`
# (add `-p smoke True -p out_dir ../output/smoke` for a quick check).

# %% tags=["parameters"]
smoke = False  # True: a quick check on short drive chunks with tiny models (CI); same outputs, meaningless numbers
out_dir = "../figures"  # figures and tables; relative paths start at notebooks/
models_dir = "../models"  # <models_dir>/planner_seed<N>/model.zip; smoke + this default: <out_dir>/smoke_models
data_root = None  # I-24 data folder; None: $I24_DATA, else ../shared/data/i24
seed = 0  # unused here (no random draws); kept for the common interface
fuel_model_file = None  # fuel model JSON; None: the packaged copy of rav4_2019_fuel_model.json
v_max = 35.0  # speed range of both plots (m/s)
accel_range = [-3.5, 3.0]  # acceleration range of the fuel map (m/s^2)
claimed_boundary = 18.0  # the paper's "unstable below 18 m/s" (m/s)

# %%
from trafficsmooth.notebook import experiments as ex

NB = ex.begin("models_overview", globals())
smoke, out_dir, models_dir, data_root, seed = NB.check_common(smoke, out_dir, models_dir, data_root, seed)
from pathlib import Path

if fuel_model_file is not None and not (isinstance(fuel_model_file, str) and Path(fuel_model_file).is_file()):
    raise ex.ParameterError(f"parameter 'fuel_model_file' = {fuel_model_file!r} is not allowed: expected None or "
                            "an existing JSON file")
v_max = ex.check_float("v_max", v_max, minimum=1.0, maximum=44.0)
if not (isinstance(accel_range, list | tuple) and len(accel_range) == 2):
    raise ex.ParameterError(f"parameter 'accel_range' = {accel_range!r} is not allowed: expected [min, max]")
accel_range = [ex.check_float(f"accel_range[{i}]", a, -10.0, 10.0) for i, a in enumerate(accel_range)]
if accel_range[0] >= accel_range[1]:
    raise ex.ParameterError(f"parameter 'accel_range' = {accel_range!r} is not allowed: min must be below max")
claimed_boundary = ex.check_float("claimed_boundary", claimed_boundary, minimum=0.0, maximum=v_max)
PARAMS = dict(smoke=smoke, out_dir=out_dir, models_dir=models_dir, data_root=data_root, seed=seed,
              fuel_model_file=fuel_model_file, v_max=v_max, accel_range=accel_range,
              claimed_boundary=claimed_boundary)

# %%
import matplotlib.pyplot as plt
import numpy as np

from trafficsmooth.common import outputs
from trafficsmooth.viz import plots

DATA_ROOT, MODELS = ex.prepare_run(out_dir, models_dir, data_root, smoke)
import json

from trafficsmooth.sim.fuel import MODEL_FILE, load_fuel_model
from trafficsmooth.sim.idm import IDM_SETS, instability_boundary, string_stability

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
                        ex.record(PARAMS, seed=seed, data_root=DATA_ROOT, fuel_model=str(FUEL_FILE),
                                  fuel_model_sha256=ex.file_sha256(FUEL_FILE), feasible_accel=FEASIBLE))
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
                        ex.record(PARAMS, seed=seed, data_root=DATA_ROOT, boundaries_m_s=bounds,
                                  idm_sets={k: vars(p) for k, p in IDM_SETS.items()}))
plt.show()
print({k: round(b, 2) for k, b in bounds.items()})
