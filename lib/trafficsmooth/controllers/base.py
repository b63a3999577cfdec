"""What every controller of the evaluation is (:class:`Controller`), the registry of controllers by name, and the
all-human baseline.

A controller drives the AVs of a :class:`~trafficsmooth.sim.simulator.Simulator`: ``reset`` at the start of a
run, ``act`` every step; its :attr:`~Controller.gap_closing` sets the AV wrapper's gap closing of the run.
:class:`IDMController` lets the AVs drive as the IDM humans; the others are the classic controllers
(:mod:`trafficsmooth.controllers.classic`), the trained policy (:class:`trafficsmooth.rl.policy.PolicyController`)
and its ONNX export (:class:`trafficsmooth.rl.export.OnnxController`).

A controller class registers under its name with :func:`register` (``@register("fs")``), in the module that
defines it; :func:`controller_class` and :func:`make` find it by that name, and
:func:`trafficsmooth.evaluation.evaluate.make_controller` (``--controller NAME``, the studies) builds it. The
registry holds the classes of the modules imported so far: :mod:`trafficsmooth.evaluation.evaluate` imports
every module that registers one (the learned controllers register from :mod:`trafficsmooth.rl`, which this
layer does not import).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import ClassVar, TypeVar

import numpy as np

from ..data.drives import Drive
from ..sim.safety import GapClosing
from ..sim.simulator import Simulator


class Controller(ABC):
    """What drives the AVs: ``act`` returns commanded accelerations (m/s^2), (n_avs,), or None for IDM.

    Args:
        gap_closing: the gap-closing wrapper's settings in the runs of this controller (the paper's by default).
    """

    name: ClassVar[str] = ""
    """The name the class is registered under (:func:`register` sets it)."""
    gap_closing: GapClosing = GapClosing()
    """The gap-closing wrapper's acceleration and h_max = max(g, τ v) in the runs of this controller (the
    simulator applies them; a run may set its own h_max)."""

    def __init__(self, gap_closing: GapClosing | None = None):
        self.gap_closing = gap_closing if gap_closing is not None else GapClosing()

    @classmethod
    def make(cls, model: str | None = None, **kwargs) -> Controller:
        """The controller of ``--controller NAME [--model PATH]``: ``cls(**kwargs)``; ``model`` is the policy file
        of the controllers that read one, and ignored by the others."""
        return cls(**kwargs)

    @abstractmethod
    def reset(self, sim: Simulator, drive: Drive | None = None) -> None:
        """Start a run on ``sim`` behind ``drive`` (None where the controller needs no drive)."""

    @abstractmethod
    def act(self, sim: Simulator) -> np.ndarray | None:
        """Commanded accelerations (m/s^2) of the AVs, (n_avs,) in ``sim.av_view()`` order, or None (IDM)."""


REGISTRY: dict[str, type[Controller]] = {}
"""Controller classes by name, in the order they registered (:func:`register`)."""

C = TypeVar("C", bound=type[Controller])


def register(name: str) -> Callable[[C], C]:
    """Class decorator: register a :class:`Controller` subclass under ``name`` (and set its ``name``). A name
    belongs to one class: registering another under it is a ValueError."""
    if not name or not isinstance(name, str):
        raise ValueError(f"a controller name is a non-empty string, got {name!r}")

    def add(cls: C) -> C:
        if not (isinstance(cls, type) and issubclass(cls, Controller)):
            raise TypeError(f"{cls!r} is not a Controller subclass (trafficsmooth.controllers.base.Controller)")
        known = REGISTRY.get(name)
        if known is not None and (known.__module__, known.__qualname__) != (cls.__module__, cls.__qualname__):
            raise ValueError(f"controller name {name!r} is taken by {known.__module__}.{known.__qualname__}")
        cls.name = name
        REGISTRY[name] = cls
        return cls

    return add


def names() -> tuple[str, ...]:
    """The registered controller names, in registration order."""
    return tuple(REGISTRY)


def controller_class(name: str) -> type[Controller]:
    """The class registered under ``name``; ValueError naming the registered ones if none is."""
    try:
        return REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; choose one of {', '.join(REGISTRY)}") from None


def make(name: str, model: str | None = None, **kwargs) -> Controller:
    """The controller registered under ``name``, built by its :meth:`Controller.make`."""
    return controller_class(name).make(model, **kwargs)


@register("idm")
class IDMController(Controller):
    """AVs drive exactly as the human IDM vehicles (the all-human baseline)."""

    @classmethod
    def make(cls, model: str | None = None, **kwargs) -> IDMController:
        """The all-human baseline takes no settings: ``model`` and ``kwargs`` (a data folder) are ignored."""
        return cls()

    def reset(self, sim: Simulator, drive: Drive | None = None) -> None:
        pass

    def act(self, sim: Simulator) -> None:
        return None
