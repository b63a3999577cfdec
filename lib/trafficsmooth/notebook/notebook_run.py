"""Where a notebook run writes, decided in one place (:func:`trafficsmooth.notebook.preamble.start`, every
notebook's first call, calls :func:`begin` and :meth:`NotebookRun.check_common`):

:func:`begin` reads the declared parameters and their defaults from the notebook's own parameters cell
(``notebooks/<notebook>.ipynb``) and fails (:class:`~trafficsmooth.notebook.params.ParameterError`) on an injected name
that cell does not declare, naming the closest declared one. :meth:`NotebookRun.check_common` checks the common
parameters (:func:`~trafficsmooth.notebook.params.check_common`) and returns the folders the run really uses:

* a smoke run never writes into figures/: an ``out_dir`` there (the default) becomes ``output/smoke/<notebook>/``
  (its tiny models then go to ``output/smoke/<notebook>/smoke_models``,
  :func:`~trafficsmooth.notebook.registry.models_root`);
* a run whose parameters differ from the defaults (its *overrides*; the location parameters and the
  output-neutral ones of :data:`NEUTRAL` do not count) writes into
  ``figures/variants/<notebook>/<key=value,...>/`` instead of figures/, never over the default outputs; an
  explicit non-empty ``suffix`` names the outputs instead (no redirect);
* a run that changes how models are trained (:data:`MODEL_PARAMETERS`) into the repository's models/ trains
  into ``models/variants/<key=value,...>/`` instead, next to (never over) the committed models;
* an ``out_dir`` outside figures/ (or already under figures/variants/) is used as given.
"""

from __future__ import annotations

import ast
import difflib
import json
import os
import types
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

from ..common import paths
from ..common.variants import VARIANTS, variant_name
from ..data.drives import DATA_ENV
from .params import CommonParameters, ParameterError, check_common

LOCATION = ("smoke", "out_dir", "models_dir", "data_root")
"""Parameters that say where a run reads and writes, not what it computes: never overrides."""
NEUTRAL = ("workers", "curves")
"""Parameters that change how a run works or whether it draws an output, never what an output holds (worker
processes; train.ipynb's ``curves``): never overrides."""
MODEL_PARAMETERS = ("iterations",)
"""Parameters that shape the models a notebook trains (train.ipynb): an override of one of them moves a
``models_dir`` that is the repository's models/ to ``models/variants/<those overrides>/``."""
IPYTHON_NAMES = frozenset({"In", "Out"})


def notebook_file(notebook: str) -> Path:
    return paths.NOTEBOOKS_DIR / f"{notebook}.ipynb"


def _code_cells(notebook: str) -> list[dict]:
    path = notebook_file(notebook)
    if not path.is_file():
        raise FileNotFoundError(f"no notebook {path} (begin() takes the notebook's name, e.g. 'fig5_av_gap')")
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    return [c for c in cells if c.get("cell_type") == "code"]


def _source(cell: Mapping) -> str:
    src = cell.get("source", "")
    return "".join(src) if isinstance(src, list) else src


def _is_parameters_cell(cell: Mapping) -> bool:
    return "parameters" in cell.get("metadata", {}).get("tags", [])


def declared_parameters(notebook: str) -> dict[str, Any]:
    """The parameters of ``notebook`` and their default values: the assignments of its cell tagged
    "parameters", each value read with :func:`ast.literal_eval`."""
    cell = next((c for c in _code_cells(notebook) if _is_parameters_cell(c)), None)
    if cell is None:
        raise ValueError(f"{notebook_file(notebook)} has no cell tagged 'parameters'")
    out: dict[str, Any] = {}
    for node in ast.parse(_source(cell)).body:
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 else \
            node.target if isinstance(node, ast.AnnAssign) and node.value is not None else None
        if not isinstance(target, ast.Name):
            continue
        assert isinstance(node, ast.Assign | ast.AnnAssign) and node.value is not None  # a target came from one
        try:
            out[target.id] = ast.literal_eval(node.value)
        except ValueError:
            raise ValueError(f"{notebook_file(notebook)}: the default of parameter {target.id!r} is not a "
                             "literal (a parameters cell holds plain values)") from None
    return out


def _assigned_names(notebook: str) -> set[str]:
    """Every name the notebook's cells other than the parameters cell bind (assignments, loops, imports, defs)."""
    names: set[str] = set()
    for cell in _code_cells(notebook):
        if _is_parameters_cell(cell):
            continue
        try:
            tree = ast.parse(_source(cell))
        except SyntaxError:  # a cell with IPython magics
            continue
        for node in ast.walk(tree):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
            elif isinstance(node, ast.Import | ast.ImportFrom):
                names |= {(a.asname or a.name).split(".")[0] for a in node.names}
            elif isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names.add(node.name)
            elif isinstance(node, ast.ExceptHandler) and node.name:
                names.add(node.name)
    return names


def _is_data(value: Any) -> bool:
    return not (isinstance(value, types.ModuleType) or isinstance(value, type) or callable(value))


# ---- comparing a passed value with its default --------------------------------------------------------------


def _literal(text: str) -> Any:
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


def normalise(value: Any, default: Any) -> Any:
    """``value`` in the form of ``default`` where papermill's ``-p`` spells it otherwise: "0 1 2" or "0,1" or
    one integer for a list, "none" for None, "30" for a number, a path string that names the same file."""
    if isinstance(value, os.PathLike):
        value = os.fspath(value)
    if hasattr(value, "item") and not isinstance(value, list | tuple | dict | str):  # a numpy scalar
        try:
            value = value.item()
        except (TypeError, ValueError):
            pass
    if isinstance(value, tuple):
        value = list(value)
    if isinstance(value, str) and value.strip().lower() == "none":
        return None  # as params.check_lane_changes reads it
    if isinstance(value, str) and not isinstance(default, str):
        text = value.strip()
        if isinstance(default, bool) and text.lower() in ("true", "false"):
            return text.lower() == "true"
        if isinstance(default, list) and not text.startswith("["):
            value = [_literal(t) for t in text.replace(",", " ").split()]
        else:
            value = _literal(text)
            value = list(value) if isinstance(value, tuple) else value
    if isinstance(default, list):
        if value is not None and not isinstance(value, list | dict):
            value = [value]
        if isinstance(value, list):
            inner = default[0] if default else None
            return [normalise(v, inner) for v in value]
    if isinstance(value, str) and isinstance(default, str) and value != default and "/" in value + default:
        base = paths.NOTEBOOKS_DIR
        try:
            if (base / value).expanduser().resolve() == (base / default).resolve():
                return default
        except (OSError, RuntimeError, ValueError):
            pass
    return value


def same_value(a: Any, b: Any) -> bool:
    """Equality that tells True from 1 and lists from tuples apart only where it matters (numbers by value)."""
    if isinstance(a, bool) or isinstance(b, bool):
        return isinstance(a, bool) and isinstance(b, bool) and a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        return a == b
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(same_value(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    try:
        return bool(a == b) and type(a) is type(b)
    except Exception:  # an exotic value: not the default
        return False


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _shown(path: Path) -> str:
    try:
        return str(path.relative_to(paths.REPO_ROOT))
    except ValueError:
        return str(path)


class NotebookRun:
    """One run of a notebook: its declared parameters and defaults, its overrides, and (after
    :meth:`check_common`) the folders it reads and writes."""

    def __init__(self, notebook: str, defaults: Mapping[str, Any], overrides: Mapping[str, Any],
                 named: bool):
        self.notebook = notebook
        self.defaults = dict(defaults)
        self.overrides = dict(overrides)
        """The parameters whose value differs from the default (normalised), location and neutral ones aside."""
        self.named = named
        """Whether an explicit non-empty ``suffix`` names the outputs."""
        self.smoke: bool | None = None
        self.given_out_dir: Path | None = None
        self.out_dir: Path | None = None
        self.models_dir: Path | None = None
        self.reason = ""

    @property
    def variant(self) -> str | None:
        """The folder name of the overrides (:func:`variant_name`); None without any."""
        return variant_name(self.overrides) if self.overrides else None

    @property
    def model_overrides(self) -> dict[str, Any]:
        return {k: v for k, v in self.overrides.items() if k in MODEL_PARAMETERS}

    @property
    def is_default(self) -> bool:
        """A run of the defaults into the repository's figures/ (not smoke, no overrides, no suffix): the run
        whose outputs are the committed ones."""
        return (self.smoke is False and not self.overrides and not self.named
                and self.out_dir == paths.FIGURES_DIR.resolve())

    def input_overrides(self, models_dir: Path | None, data_root: Path | None) -> dict[str, str]:
        """The models and data folders of a run where they are not the defaults (the repository's models/; the
        default data lookup, ``$I24_DATA`` then ../shared/data/i24): other inputs give other outputs, so for the
        figures/ redirect they count as overrides, by their path relative to the repository when inside it."""
        out = {}
        if models_dir is not None and models_dir != paths.MODELS_DIR.resolve():
            out["models_dir"] = _shown(models_dir)
        default_data = Path(os.environ.get(DATA_ENV, paths.DEFAULT_DATA_ROOT))  # as data_root(None) looks it up
        if data_root is not None and data_root != default_data.resolve():
            out["data_root"] = _shown(data_root)
        return out

    def locations(self, smoke: bool, out_dir: Path, models_dir: Path | None,
                  data_root: Path | None = None) -> tuple[Path, Path | None, str]:
        """``(out_dir, models_dir, why)`` that this run uses, for the checked ``smoke``, ``out_dir``,
        ``models_dir`` and ``data_root`` (absolute)."""
        figures, models = paths.FIGURES_DIR.resolve(), paths.MODELS_DIR.resolve()
        inputs = self.input_overrides(models_dir, data_root)
        in_figures = _inside(out_dir, figures)
        if smoke:
            if in_figures:
                return (paths.OUTPUT_DIR.resolve() / "smoke" / self.notebook, models_dir,
                        "a smoke run never writes into figures/")
            return out_dir, models_dir, "a smoke run, out_dir as given"
        if models_dir is not None and models_dir == models and self.model_overrides:
            models_dir = models / VARIANTS / variant_name(self.model_overrides)
        if not in_figures or _inside(out_dir, figures / VARIANTS):
            return out_dir, models_dir, "out_dir as given"
        if self.named:
            return out_dir, models_dir, "the outputs are named by the suffix"
        if self.overrides or inputs:
            variant = variant_name({**self.overrides, **inputs})
            return (figures / VARIANTS / self.notebook / variant, models_dir,
                    f"other parameters than the defaults: {variant}; figures/ keeps the default outputs")
        return out_dir, models_dir, "the default parameters"

    def check_common(self, smoke: Any, out_dir: Any, models_dir: Any, data_root: Any, seed: Any, *,
                     models: bool = True) -> CommonParameters:
        """:func:`~trafficsmooth.notebook.params.check_common`, with ``out_dir`` and ``models_dir`` replaced by the
        folders the run uses (see the module's docstring); prints one line saying where outputs go and why."""
        common = check_common(smoke, out_dir, models_dir, data_root, seed, models=models)
        self.smoke, self.given_out_dir = common.smoke, common.out_dir
        self.out_dir, self.models_dir, self.reason = self.locations(common.smoke, common.out_dir, common.models_dir,
                                                                    common.data_root)
        self.overrides.update(self.input_overrides(common.models_dir, common.data_root))
        where = (f"; models in {_shown(self.models_dir)}"  # locations() keeps a None models_dir None
                 if self.models_dir is not None and self.models_dir != common.models_dir else "")
        print(f"{self.notebook}: outputs in {_shown(self.out_dir)}{where} ({self.reason})")
        return common._replace(out_dir=self.out_dir, models_dir=self.models_dir)

    def outputs_of(self, notebook: str) -> Path:
        """Where ``notebook``, run with its defaults and this run's ``smoke`` and ``out_dir``, writes its
        outputs (e.g. the Table I runs that planner_ablation reads): ``output/smoke/<notebook>/`` for a smoke
        run redirected there, else the ``out_dir`` given to this run."""
        if self.given_out_dir is None:
            raise RuntimeError("call check_common first")
        if self.smoke and self.out_dir != self.given_out_dir:
            return paths.OUTPUT_DIR.resolve() / "smoke" / notebook
        return self.given_out_dir

    def __repr__(self) -> str:
        return (f"NotebookRun({self.notebook!r}, overrides={self.overrides!r}, named={self.named}, "
                f"out_dir={self.out_dir})")


NOPLANNER_SUFFIX = "_noplanner"
"""The suffix of the speed-planner ablation's outputs: the name of a variant, not a name a user chooses."""
NOPLANNER_SEEDS = (0, 1, 2)
"""The seeds of the committed no-planner models (make's ``ABLATION_SEEDS``)."""


def noplanner_defaults(defaults: Mapping[str, Any]) -> dict[str, Any]:
    """The defaults of a notebook's no-planner run, the one whose outputs (``*_noplanner``) are committed:
    ``speed_planner=False`` and, of its default seeds, those that have a no-planner model."""
    out = {**defaults, "speed_planner": False}
    if isinstance(defaults.get("seeds"), list):
        out["seeds"] = [s for s in defaults["seeds"] if s in NOPLANNER_SEEDS]
    return out


def find_overrides(defaults: Mapping[str, Any], values: Mapping[str, Any]) -> tuple[dict[str, Any], bool]:
    """``(overrides, named)`` of a run whose declared parameters have ``values`` (raw, as injected): the
    parameters that differ from ``defaults`` after :func:`normalise` (location, neutral parameters and
    ``suffix`` aside), and whether an explicit non-empty ``suffix`` names the outputs. A run without the speed
    planner, with no suffix or the ablation's own, is compared with :func:`noplanner_defaults`: the committed
    ``*_noplanner`` outputs are those of that run, and any other no-planner run is a variant."""
    suffix = values.get("suffix", defaults.get("suffix"))
    named = isinstance(suffix, str) and suffix not in ("", NOPLANNER_SUFFIX)
    planner = normalise(values.get("speed_planner", defaults.get("speed_planner")), True)
    if "speed_planner" in defaults and planner is False and suffix in (None, NOPLANNER_SUFFIX):
        defaults = noplanner_defaults(defaults)
    overrides = {}
    for name, default in defaults.items():
        if name in LOCATION or name in NEUTRAL or name == "suffix" or name not in values:
            continue
        value = normalise(values[name], default)
        if same_value(value, default):
            continue
        overrides[name] = value
    if suffix == NOPLANNER_SUFFIX and planner is not False:
        overrides["suffix"] = suffix  # the ablation's name on a run with the planner
    return overrides, named


def unknown_parameters(namespace: Mapping[str, Any], declared: Mapping[str, Any],
                       also_known: Collection[str] = ()) -> list[str]:
    """The names in ``namespace`` that look like passed parameters (plain data, not private, not IPython's
    In/Out, not the paths ``papermill --inject-paths`` adds) and that the parameters cell does not declare."""
    return sorted(k for k, v in namespace.items()
                  if not k.startswith(("_", "PAPERMILL_")) and k not in IPYTHON_NAMES and k not in declared
                  and k not in also_known and _is_data(v))


def begin(notebook: str, namespace: Mapping[str, Any]) -> NotebookRun:
    """The start of a notebook run (:func:`trafficsmooth.notebook.preamble.start` calls it first): fails
    on a passed name the parameters cell does not declare (naming the closest declared one), and finds the
    run's overrides. Then call :meth:`NotebookRun.check_common`."""
    defaults = declared_parameters(notebook)
    # run again in a live session (the cell re-executed): the names the notebook's own cells bind are not passed
    rerun = any(isinstance(r, NotebookRun) and r.notebook == notebook
                for r in (getattr(v, "where", v) for v in namespace.values()))
    unknown = unknown_parameters(namespace, defaults, _assigned_names(notebook) if rerun else set())
    if unknown:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, list(defaults), n=1, cutoff=0.0)
            hints.append(f"{name!r} (closest declared: {close[0]!r})" if close else repr(name))
        raise ParameterError(f"unknown parameter{'s' * (len(unknown) > 1)} of {notebook}: {', '.join(hints)}; "
                             f"its parameters are {sorted(defaults)}")
    overrides, named = find_overrides(defaults, {k: namespace[k] for k in defaults if k in namespace})
    return NotebookRun(notebook, defaults, overrides, named)
