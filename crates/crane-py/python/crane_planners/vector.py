"""``CraneVecEnv``: N crane environments stepped together in Rust."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._native import OUTCOMES, VecSim
from .env import CraneEnv

_SEED_LIMIT = 2**63


class CraneVecEnv(VectorEnv):
    """``num_envs`` environments of one scenario, stepped in Rust on ``threads`` threads
    (default: the machine's cores) into arrays allocated once.

    Sub-environment ``i`` reset with seed ``s`` runs the episodes a ``CraneEnv`` reset
    with seed ``s + i`` runs, for any thread count. ``autoreset_mode`` is gymnasium's
    ``NEXT_STEP`` (the default: the step after an episode ends resets that environment,
    its action ignored; reward 0, not terminated, not truncated) or ``SAME_STEP`` (an
    environment whose episode ends is reset in the same step: ``obs`` holds the next
    episode's first observation, ``infos["final_obs"]`` the last one, masked by
    ``infos["_final_obs"]``, as stable-baselines3 expects). ``infos["outcome"]`` holds each
    environment's outcome code (an index into ``OUTCOMES``; ``-1`` while running),
    ``infos["_outcome"]`` where an episode ended. With ``copy=False`` the arrays
    returned are the env's own buffers, overwritten by the next call.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 8,
        scenario: str = "loading_free",
        layout: str = "paper",
        overrides: list[str] | None = None,
        threads: int | None = None,
        copy: bool = True,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        mode = AutoresetMode(autoreset_mode)
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode {mode} is not NEXT_STEP or SAME_STEP")
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        if kwargs.get("render_mode") is not None:
            raise ValueError("CraneVecEnv does not render; use CraneEnv(render_mode='rgb_array')")
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        template = CraneEnv(scenario, layout, overrides)
        self._sim = VecSim(str(scenario), int(num_envs), layout, threads, list(overrides or []))
        self.num_envs = int(num_envs)
        self.single_observation_space = template.observation_space
        self.single_action_space = template.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.render_mode = None
        self.copy = copy
        n, d = self.num_envs, self._sim.obs_len
        self._obs = np.zeros((n, d), dtype=np.float32)
        self._rewards = np.zeros(n, dtype=np.float64)
        self._terminated = np.zeros(n, dtype=np.bool_)
        self._truncated = np.zeros(n, dtype=np.bool_)
        self._outcomes = np.full(n, -1, dtype=np.int8)
        self._actions = np.zeros((n, 3), dtype=np.float64)
        self._final = (
            np.zeros((n, d), dtype=np.float32) if mode == AutoresetMode.SAME_STEP else None
        )
        self._seeded = False

    def reset(
        self,
        *,
        seed: int | list[int] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if options:
            raise ValueError("CraneVecEnv.reset takes no options; set targets with CraneEnv")
        if seed is None and not self._seeded:
            seed = int(np.random.default_rng().integers(_SEED_LIMIT))
        if isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = None
        else:
            seeds = [int(s) for s in seed]
            if len(seeds) != self.num_envs:
                raise ValueError(f"{len(seeds)} seeds for {self.num_envs} envs")
        if seeds is not None:
            self._seeded = True
        self._sim.reset(self._obs, seeds)
        self._outcomes.fill(-1)
        return (self._obs.copy() if self.copy else self._obs), {}

    def step(self, actions):
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, 3):
            raise ValueError(
                f"actions must have shape ({self.num_envs}, 3), got {a.shape}"
            )
        np.copyto(self._actions, a)
        self._sim.step(
            self._actions,
            self._obs,
            self._rewards,
            self._terminated,
            self._truncated,
            self._outcomes,
            self._final,
        )
        ended = self._outcomes >= 0
        infos = {"outcome": self._outcomes, "_outcome": ended}
        if self._final is not None:
            infos["final_obs"] = self._final
            infos["_final_obs"] = ended
        if self.copy:
            infos = {k: v.copy() for k, v in infos.items()}
            return (
                self._obs.copy(),
                self._rewards.copy(),
                self._terminated.copy(),
                self._truncated.copy(),
                infos,
            )
        return self._obs, self._rewards, self._terminated, self._truncated, infos

    @staticmethod
    def outcome_label(code: int) -> str | None:
        """The label of an outcome code (``None`` for ``-1``, running)."""
        return OUTCOMES[code] if code >= 0 else None


__all__ = ["CraneVecEnv"]
