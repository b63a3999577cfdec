# notebooks.mk: the paper's figures and tables, one papermill-parameterised notebook each (included by Makefile).
#
#   make figures                 every notebook in dependency order: outputs in figures/, models in models/,
#                                executed copies of the notebooks in output/notebooks/ (gitignored)
#   make figures SEEDS="0 1"     fewer model seeds (default 0 1 2 3; figures 2, 4, 5 use the first one)
#   make figures ABLATION_SEEDS="0 1"  seeds of the no-planner ablation (default 0 1 2)
#   make figures CI_SEEDS="0 1 2"  seeds of both arms in the ablation's confidence intervals (default 0 1 2 3 4 5)
#   make figures ITERATIONS=500  PPO iterations of the models (paper 2500)
#                                SEEDS, ABLATION_SEEDS, CI_SEEDS or ITERATIONS other than their defaults make a make-level
#                                variant: figures in figures/variants/make/<key=value,...>/ (e.g. iterations=500),
#                                models (ITERATIONS only) in models/variants/<key=value>/, executed notebooks in
#                                output/notebooks/variants/<key=value,...>/; the committed figures, models and
#                                lane-change calibration are never rewritten
#   make smoke-figures           every notebook with -p smoke True into output/smoke/ (a few minutes, no real model)
#   make models/planner_seed0/model.zip    one model (notebooks/train.ipynb; hours on one core)
#   make clean-figures           remove what these rules generate in figures/ and output/ (never models/)
#
# Real file targets: a figure is redone when its notebook, the library or the models it reads change.
# Models are only trained when missing (delete models/<tag>/ to retrain); train_or_load also reuses a model
# only if its sidecar matches the settings and the data checksums. The notebooks run on the kernel
# "python3" that `make venv` installs into .venv (papermill -k python3).
#
# Order: models (train.ipynb, one run per seed) -> training curves (train.ipynb over all seeds, models
# cached) -> figures 2, 4, 5 and Table I; the speed-planner ablation reruns train.ipynb and table1_mpg.ipynb
# with -p speed_planner False (outputs *_noplanner), and planner_ablation.ipynb compares the two tables.

SEEDS ?= 0 1 2 3
ABLATION_SEEDS ?= 0 1 2
CI_SEEDS ?= 0 1 2 3 4 5
ITERATIONS ?= 2500
MODEL_SEED := $(firstword $(SEEDS))
NB := notebooks

# A make-level variant: the values of SEEDS, ABLATION_SEEDS and ITERATIONS that differ from the defaults above,
# named as trafficsmooth.notebook.notebook_run.variant_name names a notebook's overrides (key=value sorted by key,
# joined with commas, a list's items with "-"). Its figures go to figures/variants/make/<variant>/ and, when ITERATIONS
# differs (the only one that changes the models), its models to models/variants/<iterations=N>/; every notebook
# run is then given -p out_dir (and -p models_dir) explicitly. Without a variant the notebooks' defaults apply.
empty :=
space := $(empty) $(empty)
comma := ,
variant_list = $(subst $(space),-,$(strip $(1)))
VARIANT_KEYS :=
MODEL_VARIANT_KEYS :=
ifneq ($(strip $(ABLATION_SEEDS)),0 1 2)
VARIANT_KEYS += ablation_seeds=$(call variant_list,$(ABLATION_SEEDS))
endif
ifneq ($(strip $(CI_SEEDS)),0 1 2 3 4 5)
VARIANT_KEYS += ci_seeds=$(call variant_list,$(CI_SEEDS))
endif
ifneq ($(strip $(ITERATIONS)),2500)
VARIANT_KEYS += iterations=$(strip $(ITERATIONS))
MODEL_VARIANT_KEYS += iterations=$(strip $(ITERATIONS))
endif
ifneq ($(strip $(SEEDS)),0 1 2 3)
VARIANT_KEYS += seeds=$(call variant_list,$(SEEDS))
endif
MAKE_VARIANT := $(subst $(space),$(comma),$(strip $(VARIANT_KEYS)))
MODEL_VARIANT := $(subst $(space),$(comma),$(strip $(MODEL_VARIANT_KEYS)))
NB_OUT := output/notebooks$(if $(MAKE_VARIANT),/variants/$(MAKE_VARIANT))
FIG := figures$(if $(MAKE_VARIANT),/variants/make/$(MAKE_VARIANT))
MODELS_DIR := models$(if $(MODEL_VARIANT),/variants/$(MODEL_VARIANT))
SMOKE_OUT ?= output/smoke
PAPERMILL = $(PY) -m papermill -k python3 --cwd $(NB) --no-progress-bar

# Library code and data a figure depends on (models do not depend on it: retraining takes hours): for each
# notebook, the modules it imports and what they import in turn (scripts/notebook_deps.py writes them into
# output/notebook_deps.mk as LIB_<notebook>); the whole package if that file cannot be made.
NB_LIB := $(wildcard lib/trafficsmooth/*.py lib/trafficsmooth/*/*.py lib/trafficsmooth/*/*/*.py lib/trafficsmooth/*/*.json)
NB_DEPS := output/notebook_deps.mk
DEPS_OF := $(wildcard $(NB)/*.py) scripts/validate_synthetic_inrix.py
$(NB_DEPS): scripts/notebook_deps.py $(DEPS_OF) $(NB_LIB)
	mkdir -p $(dir $@) && $(PYTHON_BASE) scripts/notebook_deps.py $(DEPS_OF) > $@.tmp && mv $@.tmp $@
-include $(NB_DEPS)
nb_lib = $(or $(LIB_$(1)),$(NB_LIB)) data/splits.json
PLANNER_MODELS := $(foreach s,$(SEEDS),$(MODELS_DIR)/planner_seed$(s)/model.zip)
NOPLANNER_MODELS := $(foreach s,$(ABLATION_SEEDS),$(MODELS_DIR)/noplanner_seed$(s)/model.zip)
FIG_MODEL := $(MODELS_DIR)/planner_seed$(MODEL_SEED)/model.zip

# Every output is declared once, beside its rule: $(call output,notebook,target,stems) adds the notebook to
# OWN_NOTEBOOKS, the target to FIGURE_TARGETS (what `make figures` makes) and the stems (the names, without
# extension, of the files the rule writes into figures/; a stem also stands for stem_*) to GENERATED_STEMS (what
# `make clean-figures` removes). `make print-VAR` shows one of them; tests/test_makefile.py checks them against
# figures/ and notebooks/.
output = $(eval OWN_NOTEBOOKS += $(1))$(eval FIGURE_TARGETS += $(2))$(eval GENERATED_STEMS += $(3))
# $(call grid_output,...): the same for a notebook whose models come from a grid file at paper scale
# (grids/acc.toml, grids/multiagent.toml) beside the planner models: an ITERATIONS variant, whose planner models are
# its own, leaves its target out of `make figures` (it would compare models of two training lengths, and the grid's
# are not in models/variants/), and says so on stderr.
grid_output = $(eval OWN_NOTEBOOKS += $(1))$(eval GENERATED_STEMS += $(3))$(if $(MODEL_VARIANT),$(warning \
  $(1) left out of the variant $(MODEL_VARIANT): its models are grid models at paper scale),$(eval \
  FIGURE_TARGETS += $(2)))
ALL_NOTEBOOKS := $(basename $(notdir $(wildcard $(NB)/*.ipynb)))
SMOKE_ORDER := $(filter $(ALL_NOTEBOOKS),train lane_change_calibration) \
               $(filter-out train lane_change_calibration planner_ablation eval_drive_choice,$(ALL_NOTEBOOKS))

# $(call run_nb,notebook,executed copy name,papermill arguments); in a make-level variant it passes the variant's
# out_dir, and models_dir to the notebooks that have one (all but NO_MODELS_DIR)
NO_MODELS_DIR := data_overview fidelity lane_change_calibration models_overview speed_planner
variant_args = $(if $(MAKE_VARIANT),-p out_dir $(abspath $(FIG))$(if $(filter $(1),$(NO_MODELS_DIR)),, \
               -p models_dir $(abspath $(MODELS_DIR))))
run_nb = mkdir -p $(NB_OUT) && $(PAPERMILL) $(NB)/$(1).ipynb $(NB_OUT)/$(2).ipynb $(call variant_args,$(1)) $(3)
# $(call train_nb,executed copy name,papermill arguments): one model into $(MODELS_DIR), nothing drawn (curves False);
# out_dir is the scratch folder of the executed notebooks, as the run writes nothing there
train_nb = mkdir -p $(NB_OUT) && $(PAPERMILL) $(NB)/train.ipynb $(NB_OUT)/$(1).ipynb -p out_dir $(abspath $(NB_OUT)) \
           -p models_dir $(abspath $(MODELS_DIR)) -p curves False $(2)

.PRECIOUS: $(MODELS_DIR)/%/model.zip

# ---- models: one train.ipynb run per seed (no curves; the curves run below draws all seeds) --------------
$(MODELS_DIR)/planner_seed%/model.zip: | $(STAMP)
	$(call train_nb,train_planner_seed$*,-p seeds $* -p iterations $(ITERATIONS) -p speed_planner True --log-output)

$(MODELS_DIR)/noplanner_seed%/model.zip: | $(STAMP)
	$(call train_nb,train_noplanner_seed$*,-p seeds $* -p iterations $(ITERATIONS) -p speed_planner False --log-output)

# ---- training curves (and training_summary): every seed, the models are reused -----------------------------
# (the no-planner runs name their outputs with -p suffix _noplanner: their seeds, ABLATION_SEEDS, are not the
# notebooks' defaults, and a run with other parameters than the defaults that names no suffix writes into
# figures/variants/<notebook>/..., see trafficsmooth.notebook.notebook_run)
$(call output,train,$(FIG)/training_curves.png,training_curves training_summary)
$(FIG)/training_curves.png: $(PLANNER_MODELS) $(NB)/train.ipynb $(call nb_lib,train) | $(STAMP)
	$(call run_nb,train,train_planner,-p seeds "$(SEEDS)" -p iterations $(ITERATIONS) -p speed_planner True)

$(call output,train,$(FIG)/training_curves_noplanner.png,)
$(FIG)/training_curves_noplanner.png: $(NOPLANNER_MODELS) $(NB)/train.ipynb $(call nb_lib,train) | $(STAMP)
	$(call run_nb,train,train_noplanner,-p seeds "$(ABLATION_SEEDS)" -p iterations $(ITERATIONS) -p speed_planner False -p suffix _noplanner)

# ---- data and models overview: fig3_eval_drives, training_drives, drive_catalogue; fuel_map, idm_string_stability,
# acc_string_stability
$(call output,data_overview,$(FIG)/fig3_eval_drives.png,fig3_eval_drives training_drives drive_catalogue)
$(FIG)/fig3_eval_drives.png: $(NB)/data_overview.ipynb $(call nb_lib,data_overview) | $(STAMP)
	$(call run_nb,data_overview,data_overview,)

$(call output,models_overview,$(FIG)/fuel_map.png,fuel_map idm_string_stability acc_string_stability)
$(FIG)/fuel_map.png: $(NB)/models_overview.ipynb $(call nb_lib,models_overview) | $(STAMP)
	$(call run_nb,models_overview,models_overview,)

# ---- figures 2, 4, 5: one policy (the first seed) on evaluation drive 6 --------------------------------------
$(call output,fig2_av_speeds,$(FIG)/fig2_av_speeds.png,fig2_av_speeds)
$(FIG)/fig2_av_speeds.png: $(FIG_MODEL) $(NB)/fig2_av_speeds.ipynb $(call nb_lib,fig2_av_speeds) | $(STAMP)
	$(call run_nb,fig2_av_speeds,fig2_av_speeds,-p model_seed $(MODEL_SEED))

$(call output,fig4_time_space,$(FIG)/fig4_time_space.png,fig4_time_space)
$(FIG)/fig4_time_space.png: $(FIG_MODEL) $(NB)/fig4_time_space.ipynb $(call nb_lib,fig4_time_space) | $(STAMP)
	$(call run_nb,fig4_time_space,fig4_time_space,-p model_seed $(MODEL_SEED))

$(call output,fig5_av_gap,$(FIG)/fig5_av_gap.png,fig5_av_gap)
$(FIG)/fig5_av_gap.png: $(FIG_MODEL) $(NB)/fig5_av_gap.ipynb $(call nb_lib,fig5_av_gap) | $(STAMP)
	$(call run_nb,fig5_av_gap,fig5_av_gap,-p model_seed $(MODEL_SEED))

# ---- lane-change calibration (its own notebook writes data/lane_change_calibrated.json) ----------------------
ifneq ($(filter lane_change_calibration,$(ALL_NOTEBOOKS)),)
CALIBRATED := data/lane_change_calibrated.json
# (the JSON depends on the detector, the fits and the lane-change model only, not on the plotting code). Its
# figures are kept by clean-figures, as the committed JSON they document is (Table I's records name its checksum).
# The notebook rewrites the JSON only when the coefficients change (not for a new provenance alone), so a run
# that changes nothing leaves the JSON, and Table I behind it, up to date; its stamp records the run.
$(call output,lane_change_calibration,$(CALIBRATED),)
KEPT_STEMS := lane_change_detector_examples lane_change_fit lane_change_coefficients
# (a make-level variant does not depend on the calibration's inputs: it uses the committed JSON, never reruns it)
ifeq ($(MAKE_VARIANT),)
CALIBRATION_RUN := output/lane_change_calibration.done
$(CALIBRATED): $(CALIBRATION_RUN) ;
$(CALIBRATION_RUN): $(NB)/lane_change_calibration.ipynb $(wildcard lib/trafficsmooth/studies/lane_calibration/*.py) \
                    lib/trafficsmooth/sim/lanes.py $(if $(wildcard $(CALIBRATED)),,FORCE) | $(STAMP)
	$(call run_nb,lane_change_calibration,lane_change_calibration,) && touch $@
endif
FORCE:
# (the stamp lies outside $(NB_OUT), so clean-figures keeps it; a fresh clone has none and runs the notebook once,
# which keeps the JSON but rewrites the sidecars of its figures. The figures are not redrawn when only the
# plotting code, lane_change_plots.py, changes.)
endif

# ---- Table I (with the robustness rows of the calibrated lane changes) and the planner ablation -------------
$(call output,table1_mpg,$(FIG)/table1_mpg.csv,table1_mpg table1_runs mpg_by_seed table1_summary table1_dots)
$(FIG)/table1_mpg.csv: $(PLANNER_MODELS) $(NB)/table1_mpg.ipynb $(call nb_lib,table1_mpg) $(CALIBRATED) | $(STAMP)
	$(call run_nb,table1_mpg,table1_mpg,-p seeds "$(SEEDS)" -p speed_planner True)

$(call output,table1_mpg,$(FIG)/table1_mpg_noplanner.csv,)
$(FIG)/table1_mpg_noplanner.csv: $(NOPLANNER_MODELS) $(NB)/table1_mpg.ipynb $(call nb_lib,table1_mpg) $(CALIBRATED) | $(STAMP)
	$(call run_nb,table1_mpg,table1_mpg_noplanner,-p seeds "$(ABLATION_SEEDS)" -p speed_planner False -p suffix _noplanner)

# the speed-planner ablation compares the runs of both tables (table1_runs*.csv are written with table1_mpg*.csv)
# (planner_ablation_ci reruns both arms' CI_SEEDS on every drive at 4 %: 6 seeds each, more than Table I's)
$(call output,planner_ablation,$(FIG)/planner_ablation.csv,planner_ablation planner_use planner_ablation_ci)
CI_MODELS := $(foreach s,$(CI_SEEDS),$(MODELS_DIR)/planner_seed$(s)/model.zip $(MODELS_DIR)/noplanner_seed$(s)/model.zip)
$(FIG)/planner_ablation.csv: $(FIG)/table1_mpg.csv $(FIG)/table1_mpg_noplanner.csv $(PLANNER_MODELS) $(CI_MODELS) $(NB)/planner_ablation.ipynb $(call nb_lib,planner_ablation) | $(STAMP)
	$(call run_nb,planner_ablation,planner_ablation,-p seeds "$(SEEDS)" -p ci_seeds "$(CI_SEEDS)")

# ---- smoothing along the platoon (Figs. 2 and 4 claims) for the default policies ------------------------------
$(call output,smoothing,$(FIG)/smoothing_drive6.png,smoothing_drive6 smoothing_all_drives fig2_smoothing_table smoothing_slots)
$(FIG)/smoothing_drive6.png: $(PLANNER_MODELS) $(NB)/smoothing.ipynb $(call nb_lib,smoothing) | $(STAMP)
	$(call run_nb,smoothing,smoothing,-p seeds "$(SEEDS)")

# ---- the fidelity grid (grids/fidelity.toml): every configuration with trained models --------------------------
# per-configuration evaluations are cached in figures/fidelity/<configuration>/ (keyed by model checksums, kept by
# clean-figures)
GRID_MODELS := $(wildcard $(MODELS_DIR)/fidelity/*/*/model.zip)
# (the grid's spawn_authors configurations are the default models, with and without the planner)
$(call output,fidelity,$(FIG)/fidelity_grid.csv,fidelity_grid fidelity_cells fidelity_table1_dots fidelity_av_smoothing)
$(FIG)/fidelity_grid.csv: grids/fidelity.toml $(GRID_MODELS) $(PLANNER_MODELS) $(NOPLANNER_MODELS) $(NB)/fidelity.ipynb $(call nb_lib,fidelity) | $(STAMP)
	$(call run_nb,fidelity,fidelity,)

# ---- beyond the paper: classical controllers and the bound, penetration, gap thresholds, generalisation ------
SWEEP_SEEDS := $(wordlist 1,2,$(SEEDS))
$(call output,classic_controllers,$(FIG)/classic_controllers.png,classic_controllers)
$(FIG)/classic_controllers.png: $(PLANNER_MODELS) $(NB)/classic_controllers.ipynb $(call nb_lib,classic_controllers) | $(STAMP)
	$(call run_nb,classic_controllers,classic_controllers,-p seeds "$(SEEDS)")

# ---- beyond the paper: a policy that drives through adaptive cruise control (issue 22) -------------------------
# Its set-speed models are trained by grids/acc.toml (python -m trafficsmooth.grid train grids/acc.toml), not by make.
ACC_MODELS := $(wildcard models/acc/*/seed*/model.zip models/acc_set_speed_seed*/model.zip)
$(call grid_output,acc_controller,$(FIG)/acc_table1.csv,acc_table1 acc_runs acc_shares acc_per_av acc_set_speed_trace acc_action_summary acc_smoothing_per_av acc_set_speed_drive6)
$(FIG)/acc_table1.csv: $(PLANNER_MODELS) $(ACC_MODELS) $(NB)/acc_controller.ipynb $(call nb_lib,acc_controller) | $(STAMP)
	$(call run_nb,acc_controller,acc_controller,-p accel_seeds "$(SEEDS)")

# ---- beyond the paper: many AVs trained together (issue 23) -----------------------------------------------------
# Its multi-agent models are trained by grids/multiagent.toml (python -m trafficsmooth.grid train grids/multiagent.toml),
# not by make.
MULTIAGENT_MODELS := $(wildcard models/multiagent/*/seed*/model.zip)
$(call grid_output,multiagent,$(FIG)/multiagent_table1.csv,multiagent_table1 multiagent_runs multiagent_shares multiagent_per_av multiagent_penetration multiagent_smoothing_per_av)
$(FIG)/multiagent_table1.csv: $(PLANNER_MODELS) $(MULTIAGENT_MODELS) $(NB)/multiagent.ipynb $(call nb_lib,multiagent) | $(STAMP)
	$(call run_nb,multiagent,multiagent,-p single_seeds "$(SEEDS)")

# ---- SUMO as a referee: one lane and a 3-lane highway -------------------------------------------------------
# The tables it draws (figures/sumo_crosscheck*, figures/sumo_multilane*) take more than an hour on 2 cores: they are
# made by `make sumo-tables` (Makefile), committed, and kept by clean-figures; the notebook reads them.
$(call output,sumo_validation,$(FIG)/sumo_validation_traces.png,sumo_validation_traces sumo_validation_gains sumo_validation_time_space sumo_validation_multilane)
KEPT_STEMS += sumo_crosscheck sumo_multilane
# (it marks Table I's cells with the calibrated lane changes: table1_runs.csv, written with table1_mpg.csv)
$(FIG)/sumo_validation_traces.png: $(FIG_MODEL) $(NB)/sumo_validation.ipynb $(call nb_lib,sumo_validation) \
		$(wildcard figures/sumo_crosscheck.csv figures/sumo_multilane.csv) $(FIG)/table1_mpg.csv | $(STAMP)
	$(call run_nb,sumo_validation,sumo_validation,-p model_seed $(MODEL_SEED))

# ---- the six evaluation drives among the seven candidates: Table I's no-LC cells on each ------------------------
$(call output,eval_drive_choice,$(FIG)/eval_drive_candidates.csv,eval_drive_candidates)
$(FIG)/eval_drive_candidates.csv: $(FIG)/table1_mpg.csv $(PLANNER_MODELS) $(NB)/eval_drive_choice.ipynb $(call nb_lib,eval_drive_choice) | $(STAMP)
	$(call run_nb,eval_drive_choice,eval_drive_choice,-p seeds "$(SEEDS)")

$(call output,penetration_sweep,$(FIG)/penetration_sweep.png,penetration_sweep)
$(FIG)/penetration_sweep.png: $(FIG_MODEL) $(NB)/penetration_sweep.ipynb $(call nb_lib,penetration_sweep) | $(STAMP)
	$(call run_nb,penetration_sweep,penetration_sweep,-p seeds $(MODEL_SEED))

$(call output,gap_threshold_sweep,$(FIG)/gap_threshold_sweep.png,gap_threshold_sweep gap_threshold_runs gap_threshold_summary gap_threshold_retrained)
$(FIG)/gap_threshold_sweep.png: $(PLANNER_MODELS) $(NB)/gap_threshold_sweep.ipynb $(call nb_lib,gap_threshold_sweep) | $(STAMP)
	$(call run_nb,gap_threshold_sweep,gap_threshold_sweep,-p seeds "$(SWEEP_SEEDS)")

$(call output,generalisation,$(FIG)/generalisation.png,generalisation)
$(FIG)/generalisation.png: $(PLANNER_MODELS) $(NB)/generalisation.ipynb $(call nb_lib,generalisation) | $(STAMP)
	$(call run_nb,generalisation,generalisation,-p seeds "$(SWEEP_SEEDS)")

# the same for the policies trained without the speed planner (the first two ablation seeds)
$(call output,generalisation,$(FIG)/generalisation_noplanner.png,)
$(FIG)/generalisation_noplanner.png: $(NOPLANNER_MODELS) $(NB)/generalisation.ipynb $(call nb_lib,generalisation) | $(STAMP)
	$(call run_nb,generalisation,generalisation_noplanner,-p seeds "$(wordlist 1,2,$(ABLATION_SEEDS))" -p speed_planner False -p suffix _noplanner)

# ---- lane-change randomness (the named variant lc_seeds): Table I's "w/ LC" cells over several lane-change seeds
$(call output,lane_change_seeds,$(FIG)/lane_change_seeds.png,lane_change_seeds table1_lc_percentiles)
$(FIG)/lane_change_seeds.png: $(PLANNER_MODELS) $(NB)/lane_change_seeds.ipynb $(call nb_lib,lane_change_seeds) | $(STAMP)
	$(call run_nb,lane_change_seeds,lane_change_seeds,-p seeds "$(SEEDS)")

# ---- synthetic INRIX against the real INRIX of the 11 drives that have it (the table behind SyntheticParams) ----
$(call output,,$(FIG)/synthetic_inrix_rmse.csv,synthetic_inrix_rmse)
$(FIG)/synthetic_inrix_rmse.csv: scripts/validate_synthetic_inrix.py $(call nb_lib,validate_synthetic_inrix) | $(STAMP)
	$(PY) scripts/validate_synthetic_inrix.py --out $(FIG)/synthetic_inrix_rmse

# ---- the speed planner on the six evaluation drives, and synthetic against real INRIX on drive 6 ---------------
$(call output,speed_planner,$(FIG)/speed_planner_drives.png,speed_planner_drives synthetic_vs_real_inrix)
$(FIG)/speed_planner_drives.png: $(NB)/speed_planner.ipynb $(call nb_lib,speed_planner) | $(STAMP)
	$(call run_nb,speed_planner,speed_planner,)

# ---- any other notebook in notebooks/ (one without a rule above): run it with its defaults --------------------
OTHER_NOTEBOOKS := $(filter-out $(OWN_NOTEBOOKS),$(ALL_NOTEBOOKS))
FIGURE_TARGETS += $(foreach n,$(OTHER_NOTEBOOKS),$(NB_OUT)/$(n).done)
.SECONDEXPANSION:
$(NB_OUT)/%.done: $(NB)/%.ipynb $$(call nb_lib,$$*) | $(STAMP)
	$(call run_nb,$*,$*,) && touch $@

# ---- smoke: every notebook, tiny models, short drive chunks; also the no-planner path of train and table1 ---
smoke-figures: $(STAMP)
	rm -rf $(SMOKE_OUT) && mkdir -p $(SMOKE_OUT)/notebooks
	set -e; for nb in $(SMOKE_ORDER); do \
	  echo "== $$nb (smoke)"; \
	  case " $(NO_MODELS_DIR) " in *" $$nb "*) models=;; *) models="-p models_dir $(abspath $(SMOKE_OUT))/models";; esac; \
	  $(PAPERMILL) $(NB)/$$nb.ipynb $(SMOKE_OUT)/notebooks/$$nb.ipynb -p smoke True \
	    -p out_dir $(abspath $(SMOKE_OUT)) $$models; \
	done
	set -e; for nb in train table1_mpg; do \
	  echo "== $$nb (smoke, without the speed planner)"; \
	  $(PAPERMILL) $(NB)/$$nb.ipynb $(SMOKE_OUT)/notebooks/$${nb}_noplanner.ipynb -p smoke True \
	    -p speed_planner False -p out_dir $(abspath $(SMOKE_OUT)) -p models_dir $(abspath $(SMOKE_OUT))/models; \
	done
	$(PAPERMILL) $(NB)/planner_ablation.ipynb $(SMOKE_OUT)/notebooks/planner_ablation.ipynb -p smoke True \
	  -p out_dir $(abspath $(SMOKE_OUT)) -p models_dir $(abspath $(SMOKE_OUT))/models
	$(PAPERMILL) $(NB)/eval_drive_choice.ipynb $(SMOKE_OUT)/notebooks/eval_drive_choice.ipynb -p smoke True \
	  -p out_dir $(abspath $(SMOKE_OUT)) -p models_dir $(abspath $(SMOKE_OUT))/models
	@echo "smoke outputs in $(SMOKE_OUT)/"

# ---- cleaning: generated figures and tables only (models and data are kept) --------------------------------
clean-figures:
	rm -rf $(NB_OUT) $(SMOKE_OUT) $(FIG)/variants
	rm -f $(foreach s,$(GENERATED_STEMS),$(FIG)/$(s).* $(FIG)/$(s)_*.*)

# ---- every declared output (after the last declaration) ----------------------------------------------------------
figures: $(FIGURE_TARGETS)
	@echo "figures and tables are in $(FIG)/; executed notebooks in $(NB_OUT)/"

# every notebook run waits for the pair check (order-only: it never makes a figure out of date)
$(FIGURE_TARGETS) $(PLANNER_MODELS) $(NOPLANNER_MODELS) $(CALIBRATION_RUN): | notebooks-check
# and for the lane-change calibration, whose checksum every record names (order-only: a notebook that does not read the
# calibration is not redone when it changes, but runs after it, so that a fresh make -j2 figures writes one checksum)
ifneq ($(CALIBRATED),)
$(filter-out $(CALIBRATED),$(FIGURE_TARGETS)): | $(CALIBRATED)
endif

print-%:                 ## print a variable, e.g. make print-FIGURE_TARGETS
	@:$(info $($*))

.PHONY: figures smoke-figures clean-figures FORCE
