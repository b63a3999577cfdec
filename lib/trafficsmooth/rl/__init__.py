"""RL layer: the training environment and its numba kernel, the policy, PPO training, model sidecars, ONNX export."""
