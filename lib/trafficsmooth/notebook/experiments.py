"""The notebooks' one namespace (``from trafficsmooth import experiments as ex``): it re-exports the modules
that do the work, one job each:

* :mod:`trafficsmooth.notebook.notebook_run` - the start of every validation cell (``NB = ex.begin(name, globals())``):
  unknown parameters, overrides, where a smoke or variant run writes;
* :mod:`trafficsmooth.notebook.params` - parameter checks of the validation cells (``ex.check_int``, ...);
* :mod:`trafficsmooth.notebook.registry` - where models live, training settings, :func:`get_model`;
* :mod:`trafficsmooth.notebook.records` - the provenance next to every output (:func:`record`);
* :mod:`trafficsmooth.evaluation.scenarios` - single scenarios of Figs. 2, 4 and 5 (:func:`run_scenario`);
* :mod:`trafficsmooth.studies.table1` - Table I: the paper's numbers, the runs and their shapes;
* :mod:`trafficsmooth.notebook.smoke` - what smoke mode cuts (:func:`effective`).

Library code imports from those modules, not from here.
"""

from __future__ import annotations

from ..evaluation.scenarios import (  # noqa: F401
    av_ids,
    run_scenario,
    smoothness,
    vehicle_and_leader,
)
from ..studies.table1 import (  # noqa: F401
    LANE_CHANGE_LABELS,
    PAPER_PLANNER_ABLATION,
    PAPER_TABLE1,
    PAPER_THROUGHPUT_DRIVE6_4PCT_LC,
    PENETRATIONS,
    RUN_COLUMNS,
    check_comparable_runs,
    config_label,
    lane_change_label,
    lane_change_seed_dots,
    lane_change_seed_spread,
    mpg_by_seed,
    paper_layout,
    paper_value,
    penetration_label,
    planner_ablation,
    planner_ablation_by_seed,
    read_runs,
    summarize_table1,
    table1,
)
from .notebook_run import (  # noqa: F401
    NotebookRun,
    begin,
    variant_name,
)
from .params import (  # noqa: F401
    ParameterError,
    check_bool,
    check_choice,
    check_choice_list,
    check_common,
    check_dir,
    check_float,
    check_int,
    check_int_list,
    check_lane_change_list,
    check_lane_changes,
    check_planner,
    check_positive,
    check_str,
    check_suffix,
    notebook_dir,
)
from .records import (  # noqa: F401
    drive_checksums,
    file_sha256,
    record,
)
from .registry import (  # noqa: F401
    SMOKE_STEPS,
    get_model,
    get_models,
    model_dir,
    model_settings,
    model_tag,
    models_root,
    paper_train_settings,
    prepare_run,
    smoke_train_settings,
    warn_if_not_paper_settings,
)
from .smoke import (  # noqa: F401
    SMOKE,
    effective,
)
