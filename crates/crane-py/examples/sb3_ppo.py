"""Trains stable-baselines3's PPO on ``CraneLoading-Free-v0`` and evaluates the policy
with the harness beside registered planners (not run in CI: it needs torch).

    pip install stable-baselines3
    python crates/crane-py/examples/sb3_ppo.py [--steps 100000] [--seed 0] [--out DIR]

Training: 8 environments stepped in Rust (``CraneVecEnv``) behind SB3's VecEnv
adapter, SB3's default PPO hyperparameters but for the batch (``n_steps=256`` per env),
seeded. Evaluation: ``crane_planners.bench`` on the scenario's 100 evaluation targets
(the seeds every planner gets), the SB3 policy deterministic, beside ``rrt-mpc`` and
``ppo-model2`` (this workspace's PPO trained on the same scene); the tables go to
``--out`` and the summary is printed with the wall times.
"""

import argparse
import time

import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from crane_planners import CraneVecEnv, bench

SCENARIO = "loading_free"


class Sb3Adapter(VecEnv):
    """SB3's VecEnv interface over ``CraneVecEnv`` in same-step autoreset (SB3's
    convention: the last observation of an ended episode in
    ``infos[i]["terminal_observation"]``)."""

    def __init__(self, n, seed):
        self.vec = CraneVecEnv(n, SCENARIO, autoreset_mode="SameStep")
        super().__init__(n, self.vec.single_observation_space, self.vec.single_action_space)
        self._seed = seed
        self._actions = None

    def reset(self):
        obs, _ = self.vec.reset(seed=self._seed)
        self._seed = None
        return obs

    def step_async(self, actions):
        self._actions = actions

    def step_wait(self):
        obs, rew, term, trunc, info = self.vec.step(self._actions)
        done = term | trunc
        infos = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            infos[i]["terminal_observation"] = info["final_obs"][i]
            infos[i]["TimeLimit.truncated"] = bool(trunc[i] and not term[i])
        return obs, rew.astype(np.float32), done, infos

    def close(self):
        pass

    def get_attr(self, name, indices=None):
        return [getattr(self.vec, name, None)] * self.num_envs

    def set_attr(self, name, value, indices=None):
        pass

    def env_method(self, name, *args, indices=None, **kwargs):
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs

    def seed(self, seed=None):
        self._seed = seed
        return [seed] * self.num_envs


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="results/python/sb3_ppo")
    args = ap.parse_args()
    env = Sb3Adapter(8, args.seed)
    model = PPO("MlpPolicy", env, n_steps=256, seed=args.seed, verbose=0, device="cpu")
    t0 = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - t0

    def policy(obs):
        action, _ = model.predict(obs, deterministic=True)
        return np.asarray(action, dtype=np.float64)

    t0 = time.perf_counter()
    res = bench(
        SCENARIO,
        ["rrt-mpc", "ppo-model2"],
        policy,
        policy_name="sb3-ppo",
        criterion="reach",
        out=args.out,
    )
    eval_s = time.perf_counter() - t0
    print(f"trained {args.steps} steps in {train_s:.0f} s ({args.steps / train_s:.0f} steps/s)")
    print(f"evaluated in {eval_s:.0f} s; wrote {args.out}")
    for r in res.summary:
        print(f"  {r['planner']:<16} success (reached) {100 * r['success_rate']:5.1f} %")


if __name__ == "__main__":
    main()
