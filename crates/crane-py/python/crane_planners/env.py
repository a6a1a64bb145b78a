"""``CraneEnv``: one crane environment of a scenario as a ``gymnasium.Env``."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ._native import Sim

_SEED_LIMIT = 2**63


class CraneEnv(gym.Env):
    """The loader crane carrying the timber column to a target, stepped in Rust.

    Args:
        scenario: a shipped scenario's name (``loading_fence``) or a scenario file.
        layout: ``"paper"``, the paper's 10 states (Table 1: payload position, target
            position, distance, lidar warning, rope angle, step count), or
            ``"extended"`` (those, then the swing components and rates, the payload
            velocity and the lidar ranges).
        overrides: ``"field=value"`` settings applied to the scenario file, as
            ``bench-planners --set`` (``["noise.swing_rad=0.01"]``).
        render_mode: ``None`` or ``"rgb_array"`` (a top view beside a side view).

    Actions are boom-tip increments (m) in x, y, z, each within the scenario's
    ``limits.max_tip_step_m`` (the paper's action); rewards are the scenario's (Table
    2). ``terminated`` is set when the episode ended by itself (reached, collision,
    swing limit, diverged), ``truncated`` when the step budget ran out. ``info``
    holds ``outcome`` (``None`` while running), ``reward_terms`` (r1..r5), ``clipped``,
    ``lifted``, ``max_swing_rad`` and ``state``, the true state (swing angle and
    components with rates, tip, hook and payload positions and velocities, joints,
    lidar ranges), which differs from the observation only under the scenario's
    ``[noise]``. ``reset(options={"target": (x, y, z)})`` sets the target; otherwise
    it is drawn from the scenario's region with the env's seed stream.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        scenario: str = "loading_free",
        layout: str = "paper",
        overrides: list[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not one of None, 'rgb_array'")
        self._sim = Sim(str(scenario), layout, list(overrides or []))
        self.scenario = self._sim.scenario_name
        self.layout = layout
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self._sim.control_period_s)}
        low, high = self._sim.obs_bounds()
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float32)
        m = self._sim.max_tip_step_m
        self.action_space = spaces.Box(low=-m, high=m, shape=(3,), dtype=np.float64)
        self._seeded = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        if seed is None and not self._seeded:
            # First reset without a seed: a seed stream from gymnasium's entropy.
            seed = int(self.np_random.integers(_SEED_LIMIT))
        if seed is not None:
            self._seeded = True
        target = None
        if options and "target" in options:
            target = tuple(float(x) for x in options["target"])
            if len(target) != 3:
                raise ValueError(f"options['target'] must be (x, y, z), got {options['target']!r}")
        return self._sim.reset(seed, target)

    def step(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (3,):
            raise ValueError(
                f"an action is 3 boom-tip increments (x, y, z in m): got shape {a.shape}"
            )
        return self._sim.step(np.ascontiguousarray(a))

    def render(self) -> np.ndarray | None:
        if self.render_mode == "rgb_array":
            return self._sim.render()
        return None
