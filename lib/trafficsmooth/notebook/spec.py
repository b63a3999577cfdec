"""The checks of a notebook's own parameters, declared: a notebook hands :func:`~trafficsmooth.notebook.preamble.start`
a mapping from each parameter name to one of the checks built here, e.g.

    NB = start("fig5_av_gap", globals(), {
        "model_seed": spec.integer(0),
        "n_vehicles": spec.integer(2, 2000),
        "av_every": spec.integer(1, "n_vehicles"),   # a bound may name a parameter checked before
        ...
    })

A check is any callable ``check(name, value, checked) -> value``: ``value`` is the passed value, ``checked`` the
parameters checked before it (in the mapping's order, after the common ones); it returns the value the run uses or
raises :class:`~trafficsmooth.notebook.params.ParameterError` naming ``name``. The builders wrap the ``check_*``
functions of :mod:`trafficsmooth.notebook.params`; a notebook's odd parameter gets a function of its own.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping
from typing import Any

from . import params
from .params import ParameterError

Check = Callable[[str, Any, Mapping[str, Any]], Any]
Bound = int | float | str | None
"""A bound of a check: a number, None (no bound) or the name of a parameter checked before (its checked value)."""

__all__ = ["Check", "ParameterError", "boolean", "choice", "choices", "integer", "integers", "lane_change_list",
           "lane_changes", "number", "positive", "suffix", "text"]


def _bound(bound: Bound, checked: Mapping[str, Any]) -> int | float | None:
    if isinstance(bound, str):
        if bound not in checked:
            raise KeyError(f"a bound names {bound!r}, which is not checked before this parameter")
        return checked[bound]
    return bound


def boolean() -> Check:
    """True or False (:func:`~trafficsmooth.notebook.params.check_bool`)."""
    return lambda name, value, checked: params.check_bool(name, value)


def integer(minimum: Bound = None, maximum: Bound = None, optional: bool = False) -> Check:
    """An integer in [minimum, maximum]; None too when ``optional``."""
    return lambda name, value, checked: params.check_int(name, value, _bound(minimum, checked),
                                                         _bound(maximum, checked), optional=optional)


def integers(minimum: Bound = None, maximum: Bound = None, allow_empty: bool = False) -> Check:
    """A list of distinct integers in [minimum, maximum]; one integer or ``"0 1 2"`` too."""
    return lambda name, value, checked: params.check_int_list(name, value, _bound(minimum, checked),
                                                              _bound(maximum, checked), allow_empty=allow_empty)


def number(minimum: Bound = None, maximum: Bound = None) -> Check:
    """A finite real number in [minimum, maximum] (a float)."""
    return lambda name, value, checked: params.check_float(name, value, _bound(minimum, checked),
                                                           _bound(maximum, checked))


def positive() -> Check:
    """A finite real number > 0 (a float)."""
    return lambda name, value, checked: params.check_positive(name, value)


def choice(options: Iterable[Any]) -> Check:
    """One of ``options``."""
    options = list(options)
    return lambda name, value, checked: params.check_choice(name, value, options)


def choices(options: Iterable[Any], allow_empty: bool = False) -> Check:
    """A list of values out of ``options``; one value or ``"fs pi"`` too."""
    options = list(options)
    return lambda name, value, checked: params.check_choice_list(name, value, options, allow_empty=allow_empty)


def text(optional: bool = False) -> Check:
    """A non-empty string; None too when ``optional``."""
    return lambda name, value, checked: params.check_str(name, value, optional=optional)


def suffix() -> Check:
    """The output-name suffix after ``speed_planner`` (checked before it): None means "" with the planner and
    "_noplanner" without (:func:`~trafficsmooth.notebook.params.check_suffix`)."""
    return lambda name, value, checked: params.check_suffix(name, value, checked["speed_planner"])


def lane_changes(optional: bool = True) -> Check:
    """A lane-change coefficient set: "paper", "calibrated" or a JSON file; None (no lane changes) when
    ``optional``."""
    return lambda name, value, checked: params.check_lane_changes(name, value, optional=optional)


def lane_change_list() -> Check:
    """A non-empty list of lane-change sets (None, "paper", "calibrated", a JSON file)."""
    return lambda name, value, checked: params.check_lane_change_list(name, value)


def human_accel() -> Check:
    """Bounds of every follower's acceleration: None (no bound), "authors" or "LOWER,UPPER" (m/s^2)
    (:func:`~trafficsmooth.sim.safety.human_accel_bounds`)."""
    def check(name: str, value: Any, checked: Mapping[str, Any]) -> str | None:
        from ..sim.safety import human_accel_bounds

        if value is None:
            return None
        try:
            if not isinstance(value, str):
                raise ValueError("not a string")
            human_accel_bounds(value)
        except ValueError:
            raise ParameterError(f"parameter {name!r} = {value!r} is not allowed: expected None, 'authors' or "
                                 "'LOWER,UPPER' in m/s^2 with LOWER < 0 < UPPER") from None
        return value
    return check
