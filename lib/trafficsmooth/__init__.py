"""trafficsmooth: traffic-smoothing cruise controllers learned with deep RL on real I-24 trajectories.

A replication of Lichtlé, Jang, Shah, Vinitsky, Lee and Bayen, "Traffic Smoothing Controllers for
Autonomous Vehicles Using Deep Reinforcement Learning and Real-World Trajectory Data" (ITSC 2023).
"""

__version__ = "0.1.0"

ENV_ID = "trafficsmooth/TrafficSmoothing-v0"
"""gymnasium id of :class:`trafficsmooth.rl.env.TrafficSmoothingEnv`
(``gymnasium.make(ENV_ID, **EnvConfig fields)``)."""


def _register() -> None:
    from gymnasium.envs.registration import register, registry

    if ENV_ID not in registry:
        register(id=ENV_ID, entry_point="trafficsmooth.rl.env:TrafficSmoothingEnv")


_register()
