"""One controller interface: every registered name builds a Controller holding a GapClosing; a new controller plugs
in by registering; a policy's gap closing is its sidecar's; the ONNX controller runs the base initialisation."""

import json
import re
import shutil

import numpy as np
import pytest

from trafficsmooth.common.paths import REPO_ROOT
from trafficsmooth.controllers import base
from trafficsmooth.controllers.base import Controller, IDMController, register
from trafficsmooth.data.drives import eval_drive, load_drive
from trafficsmooth.evaluation import evaluate
from trafficsmooth.sim.safety import (
    GAP_CLOSING_ACCEL,
    GAP_CLOSING_MIN,
    GAP_CLOSING_PARAMS,
    GAP_CLOSING_TIME,
    GapClosing,
)
from trafficsmooth.sim.simulator import Platoon

MODEL = REPO_ROOT / "models" / "planner_seed0" / "model.zip"
needs_model = pytest.mark.skipif(not MODEL.is_file(), reason="the committed default model is missing")


@pytest.fixture
def registry(monkeypatch):
    """The registry, restored after the test (a test's controllers do not stay registered)."""
    monkeypatch.setattr(base, "REGISTRY", dict(base.REGISTRY))
    return base.REGISTRY


@pytest.fixture(scope="module")
def onnx_file(tmp_path_factory):
    from trafficsmooth.rl import export

    return export.export_onnx(MODEL, tmp_path_factory.mktemp("onnx") / "policy.onnx")


def test_the_commands_controllers_are_registered():
    assert set(base.names()) >= {"idm", "rl", "onnx", "fs", "pi"}
    for name in base.names():
        cls = base.controller_class(name)
        assert issubclass(cls, Controller) and cls.name == name


@pytest.mark.parametrize("name", ["idm", "fs", "pi", pytest.param("rl", marks=needs_model),
                                  pytest.param("onnx", marks=needs_model)])
def test_every_registered_name_builds_a_controller_with_a_gap_closing(name, request):
    model = {"rl": str(MODEL), "onnx": None}.get(name)
    if name == "onnx":
        model = str(request.getfixturevalue("onnx_file"))
    controller = evaluate.make_controller(name, model, data_root=None)
    assert isinstance(controller, Controller) and isinstance(controller, base.controller_class(name))
    assert controller.name == name
    assert isinstance(controller.gap_closing, GapClosing)
    # the committed policy was trained with the paper's gap closing, as the classic controllers run
    assert controller.gap_closing == GapClosing(GAP_CLOSING_ACCEL, GAP_CLOSING_MIN, GAP_CLOSING_TIME)
    assert evaluate.gap_closing_of(controller) is controller.gap_closing


def test_gap_closing_is_frozen_and_the_papers_by_default():
    g = GapClosing()
    assert (g.accel, g.min_gap, g.time_gap) == (1.5, 120.0, 6.0)
    with pytest.raises(AttributeError):
        g.accel = 1.0


def test_a_controller_is_abstract_and_a_name_belongs_to_one_class(registry):
    with pytest.raises(TypeError):
        Controller()
    with pytest.raises(ValueError, match=re.escape("'idm' is taken by trafficsmooth.controllers.base.IDMController")):
        register("idm")(type("OtherIDM", (IDMController,), {}))
    with pytest.raises(TypeError, match="not a Controller subclass"):
        register("plain")(object)
    with pytest.raises(ValueError, match="unknown controller 'nope'; choose one of idm, "):
        evaluate.make_controller("nope")


def test_the_policies_need_a_model():
    with pytest.raises(ValueError, match=r"--controller rl needs --model PATH \(a policy saved by"):
        evaluate.make_controller("rl")
    with pytest.raises(ValueError, match=r"--controller onnx needs --model PATH \(an ONNX export"):
        evaluate.make_controller("onnx", data_root=None)


def test_a_new_controller_plugs_in_by_registering(registry):
    @register("toy")
    class ToyController(Controller):
        """Holds every AV's speed (zero acceleration); a gap closing of its own."""

        def __init__(self, accel: float = 0.0):
            super().__init__(GapClosing(accel=1.0, min_gap=60.0, time_gap=3.0))
            self.accel = accel

        def reset(self, sim, drive=None):
            self.sim, self.drive, self.calls = sim, drive, 0

        def act(self, sim):
            self.calls += 1
            return np.full(sim.n_avs, self.accel)

    assert "toy" in base.names() and ToyController.name == "toy"
    toy = evaluate.make_controller("toy", None, accel=0.0)
    assert isinstance(toy, ToyController) and toy.accel == 0.0
    drive = load_drive(eval_drive(6))
    run = evaluate.simulate(drive, Platoon.build(20, av_every=5), toy, n_steps=300)
    assert toy.drive is drive and toy.calls == 300
    # the simulator took the controller's gap closing
    assert toy.sim.gap_closing == GapClosing(1.0, 60.0, 3.0)
    assert run.metrics["collisions"] == 0 and np.isfinite(run.metrics["system_mpg"])
    assert np.isfinite(run.metrics["av_failsafe_share"])  # the toy commanded the AVs (the all-IDM run has NaN)
    # a run's own gap closing overrides the controller's, in the simulator too
    assert evaluate.gap_closing_of(toy) == GapClosing(1.0, 60.0, 3.0)
    own = GapClosing(1.5, 240.0, 12.0)
    assert evaluate.gap_closing_of(toy, own) is own
    evaluate.simulate(drive, Platoon.build(20, av_every=5), toy, n_steps=10, gap_closing=own)
    assert toy.sim.gap_closing is own


@needs_model
def test_the_policys_gap_closing_comes_from_its_sidecar(tmp_path):
    from trafficsmooth.rl.policy import PolicyController

    model = tmp_path / "model.zip"
    shutil.copy(MODEL, model)
    record = json.loads(MODEL.with_suffix(".json").read_text())
    record["parameters"].update(gap_closing_accel=1.0, gap_closing_min=60.0, gap_closing_time=3.0,
                                failsafe_decel=-4.0)
    model.with_suffix(".json").write_text(json.dumps(record))
    controller = PolicyController.load(model)
    assert controller.gap_closing == GapClosing(accel=1.0, min_gap=60.0, time_gap=3.0, failsafe_decel=-4.0)
    given = GapClosing(accel=1.5, min_gap=240.0, time_gap=12.0)
    assert PolicyController.load(model, gap_closing=given).gap_closing is given
    # a sidecar written before the gap closing was a setting: the paper's, which those models were trained with
    for key in GAP_CLOSING_PARAMS:
        del record["parameters"][key]
    model.with_suffix(".json").write_text(json.dumps(record))
    assert PolicyController.load(model).gap_closing == GapClosing() != GapClosing(accel=1.0, min_gap=60.0,
                                                                                  time_gap=3.0)


@needs_model
def test_the_onnx_controller_runs_the_base_initialisation(onnx_file, monkeypatch):
    from trafficsmooth.rl import export
    from trafficsmooth.rl.policy import BasePolicyController

    inits = []
    original = Controller.__init__

    def spy(self, gap_closing=None):
        inits.append((type(self), gap_closing))
        original(self, gap_closing)

    monkeypatch.setattr(Controller, "__init__", spy)
    controller = export.OnnxController(onnx_file)
    assert inits == [(export.OnnxController, GapClosing())]
    assert isinstance(controller, BasePolicyController) and vars(controller)["gap_closing"] == GapClosing()
    assert (controller.speed_planner, controller.action_repeat, controller.data_root) == (True, 10, None)
    assert controller.n_obs == evaluate.make_controller("rl", str(MODEL)).n_obs
    # the metadata carries the gap closing; arguments override it
    meta = export.read_metadata(onnx_file)
    assert export.metadata_gap_closing(meta) == GapClosing(meta["gap_closing_accel"], meta["gap_closing_min"],
                                                           meta["gap_closing_time"])
    given = GapClosing(accel=1.0)
    assert export.OnnxController(onnx_file, gap_closing=given, speed_planner=False).gap_closing is given
    assert export.metadata_gap_closing({"n_obs": 22}) == GapClosing()  # metadata that names none: the paper's


def test_a_planner_policy_can_be_fed_constant_or_another_drives_targets():
    """issue 24, item 5 (a): the targets a planner policy sees can come from another source than its drive."""
    from trafficsmooth.controllers.planner import DEFAULT_TARGET_SPEED, make_planner
    from trafficsmooth.rl.policy import PolicyController
    from trafficsmooth.sim.simulator import LeaderSchedule, Simulator

    drive, other = load_drive(eval_drive(6)), load_drive(eval_drive(1))
    sim = Simulator(Platoon.build(30, av_every=10), LeaderSchedule.from_drive(drive, 0, 20))
    t, x = np.full(3, 900.0), np.array([2000.0, 5000.0, 9000.0])
    own = make_planner(drive, True).targets(t, x)
    seen = {}
    for source in (None, "constant", other.name):
        c = PolicyController.load(MODEL, targets_from=source)
        c.reset(sim, drive)
        seen[source] = c.planner.targets(t, x)
    np.testing.assert_array_equal(seen[None], own)
    assert (seen["constant"] == DEFAULT_TARGET_SPEED).all()
    np.testing.assert_array_equal(seen[other.name], make_planner(other, True).targets(t, x))
    assert not np.array_equal(seen[other.name], own)
