"""The robotic loader crane of crane-planners from Python.

- ``CraneEnv``: one crane environment as a ``gymnasium.Env`` (the Rust simulation:
  rapier3d, the paper's states and rewards).
- ``CraneVecEnv``: N environments stepped in Rust on threads, as a
  ``gymnasium.vector.VectorEnv`` with next-step autoreset.
- ``bench``: registered planners (``rrt-mpc``, the PPO models, ...) and a Python
  policy on the same seeded targets of a scenario, with the harness's metrics.
- ``planner_actions``: the boom-tip increments a registered planner commanded in one
  episode.

Ids registered with gymnasium, one per shipped evaluation scenario:
``CraneLoading-Free-v0``, ``CraneLoading-Fence-v0``, ``CraneUnloading-Free-v0``,
``CraneUnloading-Fence-v0``; ``gymnasium.make("Crane-v0", scenario=PATH)`` takes any
scenario file.
"""

from ._native import OUTCOMES, __version__
from .bench import bench, planner_actions
from .env import CraneEnv
from .vector import CraneVecEnv

__all__ = [
    "OUTCOMES",
    "CraneEnv",
    "CraneVecEnv",
    "bench",
    "planner_actions",
    "register_envs",
    "__version__",
]

#: The registered ids and the shipped scenario each runs.
ENV_IDS = {
    "CraneLoading-Free-v0": "loading_free",
    "CraneLoading-Fence-v0": "loading_fence",
    "CraneUnloading-Free-v0": "unloading_free",
    "CraneUnloading-Fence-v0": "unloading_fence",
}


def register_envs() -> None:
    """Registers the ids of ``ENV_IDS`` and ``Crane-v0`` with gymnasium (done on import)."""
    import gymnasium

    for env_id, scenario in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(
                id=env_id,
                entry_point="crane_planners.env:CraneEnv",
                kwargs={"scenario": scenario},
                vector_entry_point="crane_planners.vector:CraneVecEnv",
            )
    if "Crane-v0" not in gymnasium.registry:
        gymnasium.register(
            id="Crane-v0",
            entry_point="crane_planners.env:CraneEnv",
            vector_entry_point="crane_planners.vector:CraneVecEnv",
        )


register_envs()
