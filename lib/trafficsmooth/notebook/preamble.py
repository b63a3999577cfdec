"""The one call that starts every notebook (its validation cell, right after the parameters cell):

    from trafficsmooth.notebook import spec
    from trafficsmooth.notebook.preamble import start

    NB = start("table1_mpg", globals(), {"seeds": spec.integers(0), ...}, models="seeds",
               cut=("seeds", "n_vehicles", "n_steps"), many_runs=True, paper_settings=True)

:func:`start` fails on a passed name the parameters cell does not declare
(:func:`~trafficsmooth.notebook.notebook_run.begin`), checks the common parameters (``smoke``, ``out_dir``,
``data_root`` and, where declared, ``models_dir`` and ``seed``) and then the notebook's own ones with the checks
of its ``spec`` (:mod:`trafficsmooth.notebook.spec`), all before anything is written; decides where the run writes
(smoke runs into ``output/smoke/<notebook>/``, runs with other parameters than the defaults into
``figures/variants/<notebook>/<key=value,...>/``: :mod:`~trafficsmooth.notebook.notebook_run`), makes that folder
and returns a :class:`Run`. The checked values replace the passed ones in ``namespace`` (the notebook's
``globals()``), so the notebook's cells read every parameter, checked, by its own name; ``out_dir`` is then the
folder the run writes into.
"""

from __future__ import annotations

import functools
from collections.abc import Iterable, Mapping, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType, SimpleNamespace
from typing import Any

from . import records
from .notebook_run import NotebookRun, begin
from .registry import get_models, models_root, warn_if_not_paper_settings
from .smoke import effective
from .spec import Check

COMMON = ("smoke", "out_dir", "models_dir", "data_root", "seed")
"""The parameters :func:`start` checks itself; every notebook declares ``smoke``, ``out_dir`` and ``data_root``,
the ones that read or train models ``models_dir``, the ones with random draws ``seed``."""
REQUIRED = ("smoke", "out_dir", "data_root")
CUTS = ("n_vehicles", "n_steps", "seeds", "drives", "workers")
"""The parameters smoke mode may cut (:func:`~trafficsmooth.notebook.smoke.effective`)."""


@dataclass(frozen=True)
class Run:
    """One run of a notebook, as :func:`start` checked and placed it."""

    notebook: str
    params: Mapping[str, Any]
    """Every declared parameter, checked, in the parameters cell's order (read-only): what the records name."""
    smoke: bool
    out_dir: Path
    """The folder the run writes into (absolute; made by :func:`start`)."""
    data_root: str | None
    """The data folder every library call is given; None: the default lookup ($I24_DATA, then ../shared/data/i24)."""
    models_dir: Path | None
    """The folder the run reads (and train.ipynb writes) models in: ``params["models_dir"]``, or in smoke mode,
    for the repository's models/, ``<out_dir>/smoke_models`` (:func:`~trafficsmooth.notebook.registry.models_root`);
    None for a notebook without ``models_dir``."""
    seed: int | None
    """The ``seed`` parameter (the seed of the records); None for a notebook without one."""
    effective: SimpleNamespace
    """The values the run uses for the parameters smoke mode cuts (``cut`` of :func:`start`), and always
    ``n_steps``; record them with ``vars(NB.effective)``."""
    where: NotebookRun = field(repr=False)
    """The run's overrides and why it writes where it does
    (:class:`~trafficsmooth.notebook.notebook_run.NotebookRun`)."""
    model_seeds: tuple[int, ...] = ()
    """The seeds of the models :attr:`models` gets (``models`` of :func:`start`)."""
    speed_planner: bool = True
    """Which of each seed's models :attr:`models` gets: with or without the speed planner."""
    paper_settings: bool = field(default=False, repr=False)

    @property
    def is_default(self) -> bool:
        """A run of the defaults into the repository's figures/: the run whose outputs are the committed ones."""
        return self.where.is_default

    def outputs_of(self, notebook: str) -> Path:
        """Where ``notebook``, run with its defaults and this run's ``smoke`` and ``out_dir``, writes its outputs
        (:meth:`~trafficsmooth.notebook.notebook_run.NotebookRun.outputs_of`)."""
        return self.where.outputs_of(notebook)

    @functools.cached_property
    def models(self) -> dict[int, Path]:
        """The ``model.zip`` of each of :attr:`model_seeds` (:func:`~trafficsmooth.notebook.registry.get_models`;
        in smoke mode tiny ones are trained on first use, seconds); outside smoke mode, with ``paper_settings``,
        a warning for each model not trained with the paper's settings."""
        if self.models_dir is None:
            raise RuntimeError(f"{self.notebook} has no models_dir parameter: it reads no models")
        paths, _ = get_models(self.models_dir, self.model_seeds, self.speed_planner, smoke=self.smoke,
                              data_root=self.data_root)
        if self.paper_settings and not self.smoke:
            for path in paths.values():
                warn_if_not_paper_settings(path)
        return paths

    @property
    def tags(self) -> dict[str, Path]:
        """:attr:`models` by tag (``planner_seed0``, ...), for the records."""
        from .registry import model_tag

        return {model_tag(s, self.speed_planner): p for s, p in self.models.items()}

    @property
    def model(self) -> Path:
        """The one model of a run with one model seed (Figs. 2, 4, 5)."""
        if len(self.model_seeds) != 1:
            raise RuntimeError(f"{self.notebook} reads {len(self.model_seeds)} models, not one")
        return self.models[self.model_seeds[0]]

    @property
    def tag(self) -> str:
        """The tag of :attr:`model`."""
        self.model  # noqa: B018 - one model, or the error
        return next(iter(self.tags))

    def record(self, drives: Iterable[str] = (), models: Mapping[str, Path] | None = None, **extra) -> dict:
        """The provenance of an output (:func:`~trafficsmooth.notebook.records.record`) with this run's
        parameters, seed and data folder: ``drives`` used, ``models`` by tag, ``extra`` entries at the top level."""
        return records.record(self.params, drives, models=models, seed=self.seed, data_root=self.data_root,
                              **extra)


def _check_spec(notebook: str, declared: Mapping[str, Any], spec: Mapping[str, Check],
                models: str | None, cut: Iterable[str]) -> None:
    """The notebook's own call is consistent: every declared parameter has one check, and ``models`` and ``cut``
    name declared parameters (a mistake of the notebook, not of its user: TypeError)."""
    missing = [n for n in REQUIRED if n not in declared]
    unchecked = [n for n in declared if n not in COMMON and n not in spec]
    undeclared = [n for n in [*spec, *cut, *([models] if models else [])] if n not in declared]
    common = [n for n in spec if n in COMMON]
    wrong = [n for n in cut if n not in CUTS]
    problems = [f"{what} {names}" for what, names in (
        ("the parameters cell lacks", missing), ("no check for", unchecked), ("not declared:", undeclared),
        ("checked by start itself, not by the spec:", common), ("smoke mode cuts only " + str(CUTS) + ", not", wrong))
        if names]
    if problems:
        raise TypeError(f"start({notebook!r}, ...): " + "; ".join(problems))


def start(notebook: str, namespace: MutableMapping[str, Any], spec: Mapping[str, Check] | None = None, *,
          models: str | None = None, cut: Iterable[str] = (), many_runs: bool = False,
          paper_settings: bool = False) -> Run:
    """Check and place a run of ``notebook`` (see the module's docstring) and return it.

    ``spec``: the check of each parameter of the notebook's own (all but the common ones), in an order where a
    check that reads another parameter comes after it. ``models``: the parameter holding the seeds of the
    models the run reads (a list or one integer; with the ``speed_planner`` parameter where declared, else the
    planner models): :attr:`Run.models`. ``cut``: the parameters smoke mode cuts, ``many_runs`` the tighter step
    limit (:func:`~trafficsmooth.notebook.smoke.effective`): :attr:`Run.effective`; the model seeds are the cut
    ones when ``cut`` names them. ``paper_settings``: warn for models not trained with the paper's settings.
    """
    spec = dict(spec or {})
    cut = tuple(cut)
    where = begin(notebook, namespace)
    declared = where.defaults
    _check_spec(notebook, declared, spec, models, cut)
    common = where.check_common(namespace["smoke"], namespace["out_dir"], namespace.get("models_dir"),
                                namespace["data_root"], namespace.get("seed", 0), models="models_dir" in declared)
    checked: dict[str, Any] = {name: getattr(common, name) for name in COMMON if name in declared}
    for name, check in spec.items():
        checked[name] = check(name, namespace[name], checked)
    values = {name: checked[name] for name in declared}
    namespace.update(values)

    common.out_dir.mkdir(parents=True, exist_ok=True)
    data = None if common.data_root is None else str(common.data_root)
    models_folder = None if common.models_dir is None else models_root(common.models_dir, common.out_dir,
                                                                      common.smoke)
    shown = f"; models in {models_folder}" if models_folder is not None else ""
    print(f"outputs in {common.out_dir}{shown}; data in {data or 'the default folder'}; smoke={common.smoke}")

    eff = effective(common.smoke, many_runs=many_runs, **{name: values[name] for name in cut})
    seeds: tuple[int, ...] = ()
    if models is not None:
        given = eff.seeds if models == "seeds" and "seeds" in cut else values[models]
        seeds = tuple(given) if isinstance(given, list | tuple) else (given,)
    return Run(notebook=notebook, params=MappingProxyType(values), smoke=common.smoke, out_dir=common.out_dir,
               data_root=data, models_dir=models_folder, seed=common.seed if "seed" in declared else None,
               effective=eff, where=where, model_seeds=seeds, speed_planner=values.get("speed_planner", True),
               paper_settings=paper_settings)
