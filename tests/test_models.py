"""Every committed model loads with :func:`trafficsmooth.rl.policy.load_ppo` and acts as its saved weights say.

The models store their policy class by the import path it had when they were trained
(``trafficsmooth.policy.AugmentedValuePolicy``, before the package's layout); ``load_ppo`` gives the class
instead. Its deterministic actions on fixed observations must equal a forward pass of the actor computed
directly from the ``policy.pth`` inside the zip (torch only, nothing of the package), so that the loading
path cannot have changed what a model does.
"""

import io
import zipfile

import numpy as np
import pytest
import torch as th

from trafficsmooth.common.paths import MODELS_DIR
from trafficsmooth.rl.policy import AugmentedValuePolicy, load_ppo

MODELS = sorted(MODELS_DIR.glob("**/model.zip"))


def direct_actions(path, obs: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """Mean actions of the actor (tanh MLP then ``action_net``, linear or linear + tanh) from the zip's state dict,
    clipped as SB3 does."""
    with zipfile.ZipFile(path) as z:
        sd = th.load(io.BytesIO(z.read("policy.pth")), map_location="cpu", weights_only=True)
    layers = sorted({int(k.split(".")[2]) for k in sd if k.startswith("mlp_extractor.policy_net.")})
    n_in = sd[f"mlp_extractor.policy_net.{layers[0]}.weight"].shape[1]
    with th.no_grad():
        x = th.as_tensor(obs)[:, :n_in]
        for i in layers:
            x = th.tanh(th.nn.functional.linear(x, sd[f"mlp_extractor.policy_net.{i}.weight"],
                                                sd[f"mlp_extractor.policy_net.{i}.bias"]))
        if "action_net.weight" in sd:  # the linear mean (the paper's)
            a = th.nn.functional.linear(x, sd["action_net.weight"], sd["action_net.bias"]).numpy()
        else:  # --action-mean tanh: the linear head, then a tanh
            a = th.tanh(th.nn.functional.linear(x, sd["action_net.0.weight"], sd["action_net.0.bias"])).numpy()
    return np.clip(a, low, high)


def test_committed_models_exist():
    assert len(MODELS) >= 7, MODELS


@pytest.mark.parametrize("path", MODELS, ids=[str(p.parent.relative_to(MODELS_DIR)) for p in MODELS])
def test_committed_model_loads_and_acts_as_saved(path):
    model = load_ppo(path)
    assert type(model.policy) is AugmentedValuePolicy
    n_obs = model.observation_space.shape[0]
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, size=(100, n_obs)).astype(np.float32)
    actions, _ = model.predict(obs, deterministic=True)
    # one action per observation; two where the policy chooses the ACC's gap setting too (rl.acc_action)
    assert actions.shape == (100, model.action_space.shape[0]) and model.action_space.shape[0] in (1, 2)
    assert np.isfinite(actions).all()
    np.testing.assert_array_equal(actions, direct_actions(path, obs, model.action_space.low, model.action_space.high))
