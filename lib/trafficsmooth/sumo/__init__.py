"""Eclipse SUMO as an independent referee of the one-lane simulator (issue 21, the one-lane cross-check).

The same platoon (the project's start state, every spawn rule), behind the same trajectory leader, is driven
by SUMO's own IDM, with the project's IDM parameters, one IDM sub-step, the ballistic update and dt = 0.1 s; the
AVs are driven by the project's controllers through :class:`~trafficsmooth.sumo.adapter.SumoSimulator`, which
exposes the interface they read from :class:`~trafficsmooth.sim.simulator.Simulator` and applies the project's
AV wrappers in Python. Both engines are recorded into a :class:`~trafficsmooth.evaluation.metrics.Recorder`, so
:func:`~trafficsmooth.evaluation.metrics.score` scores both the same way.

Modules: :mod:`.network` (SUMO's binaries, the road built with netconvert, the vehicle types and routes),
:mod:`.adapter` (the simulator interface on a running SUMO), :mod:`.runner` (one SUMO simulation per
process: libsumo runs one per process), :mod:`.crosscheck` (both engines side by side, the numbers compared),
:mod:`.__main__` (``python -m trafficsmooth.sumo crosscheck``). A multi-lane highway would add its own network
and adapter beside these (the seam: :func:`.network.write_network` takes the lane count).

SUMO is optional: nothing here imports it at import time; :func:`.network.require_sumo` raises
:class:`SumoMissingError` (one line saying how to install it) when a SUMO run is asked for.
"""

from __future__ import annotations

INSTALL_HINT = ("install it with 'pip install -e .[sumo]' (or 'pip install -r environment.lock', which pins "
                "eclipse-sumo, libsumo, sumolib and traci 1.28.0)")
"""How to get SUMO, in every error that says it is missing."""


class SumoError(ValueError):
    """A SUMO run that cannot be made: SUMO missing, netconvert failing, a drive longer than the road. A
    ValueError, so the commands print it as one ``error:`` line and exit 2."""


class SumoMissingError(SumoError):
    """SUMO (the ``eclipse-sumo`` wheel with its binaries, or ``libsumo``) cannot be imported."""


def main(argv: list[str] | None = None) -> int:
    """``python -m trafficsmooth.sumo``'s ``main`` (:mod:`trafficsmooth.sumo.__main__`), importable from the package."""
    from .__main__ import main as command

    return command(argv)
