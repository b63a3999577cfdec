"""SUMO's binaries, the road and the platoon as SUMO files.

The road is one straight edge ``road`` from lane position 0 to ``length`` (m), built by ``netconvert`` from
plain node and edge XML (its stderr is in the error when it fails). Lane position ``s`` of a vehicle's front
is the project's position ``x`` plus an offset (:func:`road_layout`), so that the last follower starts
``ROAD_MARGIN`` metres after the start of the road and the leader ends ``ROAD_MARGIN`` metres before its end.

Vehicle types (:func:`vehicle_types`): the humans are SUMO's IDM with the project's parameters
(:class:`~trafficsmooth.sim.idm.IDMParams`: accel a, decel b, delta, tau T, minGap s0, maxSpeed v0),
``stepping`` = dt (one IDM sub-step), ``speedDev`` 0 (no random desired speed), ``speedFactor`` 1,
``collisionMinGapFactor`` 0 (only an overlap is a collision; SUMO's default 0.5 counts a gap under 1 m), a large
``emergencyDecel`` (SUMO never limits the IDM's braking); length 5 m as the project's
:data:`~trafficsmooth.sim.simulator.VEHICLE_LENGTH`. The leader and the AVs get the same type with a high
``maxSpeed``: they are driven with ``setSpeed`` under speedMode 0. Every vehicle departs at t = 0 with
``insertionChecks="none"`` at its project start position and speed, written at full precision
(``repr(float(x))``).
"""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
from collections.abc import Mapping, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ..sim.idm import IDMParams
from ..sim.simulator import AV, LEADER, VEHICLE_LENGTH
from . import INSTALL_HINT, SumoError, SumoMissingError

EDGE = "road"
"""The id of the one edge (its lane is ``road_0``)."""
LANE = f"{EDGE}_0"
ROAD_MARGIN = 100.0
"""Road before the last follower's start and after the leader's end (m)."""
LANE_SPEED = 100.0
"""Speed limit of the lane (m/s): above every IDM v0, so that SUMO's desired speed is the vType's maxSpeed = v0."""
DRIVEN_MAX_SPEED = 100.0
"""maxSpeed of the leader and AV types (m/s): they are driven by setSpeed and must not be capped by SUMO."""
EMERGENCY_DECEL = 1000.0
"""decel limit SUMO may never impose on the IDM (m/s^2): larger than any IDM braking."""
TYPE_OF_KIND = {LEADER: "leader", AV: "av"}
"""SUMO vType of each project vehicle kind (anything else is "human")."""


def require_sumo():
    """The ``sumo`` module of the eclipse-sumo wheel (its ``SUMO_HOME`` holds the binaries); SumoMissingError
    saying how to install it when it (or libsumo) cannot be imported. libsumo's note on import that it was built
    against another Arrow than the installed pyarrow is silenced: it concerns SUMO's Parquet output, unused here."""
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # libsumo prints a pyarrow version note on import
            import libsumo  # noqa: F401
        import sumo
    except ImportError as e:
        raise SumoMissingError(f"SUMO is not installed ({e}); {INSTALL_HINT}") from None
    return sumo


def binary(name: str) -> Path:
    """Path of SUMO's binary ``name`` (``netconvert``, ``sumo``) in the installed eclipse-sumo wheel."""
    path = Path(require_sumo().SUMO_HOME) / "bin" / name
    if not path.exists():
        raise SumoMissingError(f"SUMO's {name} is not at {path}; {INSTALL_HINT}")
    return path


def road_layout(x_start: np.ndarray, leader_x_end: float) -> tuple[float, float]:
    """(offset, length) in m: lane position = x + offset; the road holds every start position ``x_start`` (m,
    fronts, the last one a vehicle length plus ``ROAD_MARGIN`` from the start) and the leader's last position."""
    offset = ROAD_MARGIN + VEHICLE_LENGTH - float(np.min(x_start))
    return offset, offset + float(leader_x_end) + ROAD_MARGIN


def check_fits(length: float, offset: float, leader_x_end: float) -> None:
    """SumoError when the leader's last position (m) would run past the end of a road of ``length`` m."""
    end = offset + float(leader_x_end)
    if end > length:
        raise SumoError(f"the drive is longer than the road: the leader ends at lane position {end:.1f} m of a "
                        f"{length:.1f} m road; build the road with road_layout (or a longer road_length)")


def write_network(folder: Path, length: float, lanes: int = 1) -> Path:
    """Build the straight road of ``length`` m with ``lanes`` lanes by netconvert in ``folder``; the net file.

    SumoError with netconvert's stderr when it fails."""
    if not length > 0:
        raise SumoError(f"the road length must be > 0 m, got {length}")
    folder = Path(folder)
    nodes = folder / "road.nod.xml"
    edges = folder / "road.edg.xml"
    net = folder / "road.net.xml"
    nodes.write_text('<nodes>\n    <node id="start" x="0.0" y="0.0"/>\n'
                     f'    <node id="end" x={quoteattr(repr(float(length)))} y="0.0"/>\n</nodes>\n')
    edges.write_text(f'<edges>\n    <edge id="{EDGE}" from="start" to="end" numLanes="{int(lanes)}" '
                     f'speed="{LANE_SPEED}"/>\n</edges>\n')
    cmd = [str(binary("netconvert")), "--node-files", str(nodes), "--edge-files", str(edges), "--output-file",
           str(net), "--no-turnarounds", "true", "--offset.disable-normalization", "true", "--no-warnings", "true"]
    done = subprocess.run(cmd, capture_output=True, text=True, env=_env())
    if done.returncode != 0 or not net.exists():
        tail = " | ".join(line for line in (done.stderr or done.stdout).strip().splitlines()[-5:])
        raise SumoError(f"netconvert failed (exit {done.returncode}) building {net}: {tail or 'no output'}")
    return net


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["SUMO_HOME"] = str(require_sumo().SUMO_HOME)
    return env


def vehicle_types(idm: IDMParams, dt: float) -> str:
    """The ``<vType>`` elements of the humans (SUMO's IDM, the project's parameters), the leader and the AVs."""
    def vtype(name: str, max_speed: float) -> str:
        attrs = dict(id=name, carFollowModel="IDM", accel=idm.a, decel=idm.b, emergencyDecel=EMERGENCY_DECEL,
                     apparentDecel=idm.b, delta=idm.delta, tau=idm.T, minGap=idm.s0, maxSpeed=max_speed,
                     length=VEHICLE_LENGTH, stepping=dt, speedDev=0.0, speedFactor=1.0, sigma=0.0,
                     collisionMinGapFactor=0.0)
        return "    <vType " + " ".join(f"{k}={quoteattr(_num(v))}" for k, v in attrs.items()) + "/>"

    return "\n".join([vtype("human", idm.v0), vtype("leader", DRIVEN_MAX_SPEED), vtype("av", DRIVEN_MAX_SPEED)])


def _num(v) -> str:
    return v if isinstance(v, str) else repr(float(v))


def vehicle_ids(n: int) -> list[str]:
    """SUMO ids of the project's slots 0..n-1 (slot 0 the leader): ``v0``, ``v1``, ..."""
    return [f"v{i}" for i in range(n)]


def write_routes(folder: Path, kinds: Sequence[int], positions: np.ndarray, speeds: np.ndarray, idm: IDMParams,
                 dt: float, lanes: Sequence[int] | None = None, lane_change: Mapping[str, float] | None = None,
                 name: str = "platoon.rou.xml") -> Path:
    """The route file ``name``: the vehicle types, one route over the road and one vehicle per slot (leader first)
    at lane position ``positions`` (m, fronts) and speed ``speeds`` (m/s), in lane ``lanes`` (default 0), all
    departing at t = 0 unchecked. ``lane_change``: LC2013 parameters of the humans (the multi-lane highway)."""
    ids = vehicle_ids(len(kinds))
    types = vehicle_types(idm, dt)
    if lane_change is not None:
        lc = " ".join(f"{k}={quoteattr(repr(float(v)))}" for k, v in lane_change.items())
        types = types.replace('<vType id="human" ', f'<vType id="human" laneChangeModel="LC2013" {lc} ', 1)
    lanes = [0] * len(kinds) if lanes is None else lanes
    lines = ["<routes>", types, f'    <route id="r" edges="{EDGE}"/>']
    for vid, kind, lane, pos, speed in zip(ids, kinds, lanes, positions, speeds, strict=True):
        lines.append(f'    <vehicle id="{vid}" type="{TYPE_OF_KIND.get(int(kind), "human")}" route="r" depart="0" '
                     f'departLane="{int(lane)}" departPos={quoteattr(repr(float(pos)))} '
                     f'departSpeed={quoteattr(repr(float(speed)))} insertionChecks="none"/>')
    lines.append("</routes>\n")
    path = Path(folder) / name
    path.write_text("\n".join(lines))
    return path


def sumo_arguments(net: Path, routes: Path, dt: float) -> list[str]:
    """The command line of the SUMO run: ballistic update, step dt, collisions kept (warned, never teleported),
    no jam teleporting, no random speed deviation."""
    return [str(binary("sumo")), "--net-file", str(net), "--route-files", str(routes), "--step-length", repr(dt),
            "--step-method.ballistic", "true", "--collision.action", "warn", "--collision.mingap-factor", "0",
            "--collision.check-junctions", "false", "--time-to-teleport", "-1", "--default.speeddev", "0",
            "--seed", "0", "--no-step-log", "true", "--no-warnings", "true", "--begin", "0"]
