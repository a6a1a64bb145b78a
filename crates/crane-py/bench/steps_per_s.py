"""Steps per second of the Python bindings against the Rust env, in one run.

    python crates/crane-py/bench/steps_per_s.py [--steps 6000] [--threads 2]

Every rate runs the same stream of seeded random boom-tip increments on
``loading_fence`` (episodes reset when they end, resets included): the Rust env alone
on one thread, ``CraneEnv.step`` from Python, and ``CraneVecEnv`` at N = 1, 8, 64 on
``--threads`` threads (``copy=False``). Each is the best of 3 runs; the machine is shared,
so read the ratios, which this prints beside the rates.
"""

import argparse
import time

import numpy as np

from crane_planners import CraneEnv, CraneVecEnv
from crane_planners._native import rust_steps_per_s

SCENARIO = "loading_fence"


def best(f, repeats=3):
    return max(f() for _ in range(repeats))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=6000, help="steps per run and env")
    ap.add_argument("--threads", type=int, default=2, help="threads of the vector env")
    args = ap.parse_args()
    env = CraneEnv(SCENARIO)
    m = env.action_space.high[0]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-m, m, size=(args.steps, 3))

    rust = best(lambda: rust_steps_per_s(SCENARIO, actions, 1))

    def single():
        env.reset(seed=1)
        done = False
        t0 = time.perf_counter()
        for a in actions:
            if done:
                env.reset()
                done = False
            else:
                _, _, term, trunc, _ = env.step(a)
                done = term or trunc
        return len(actions) / (time.perf_counter() - t0)

    py_single = best(single)
    print(f"Rust env, 1 thread:          {rust:9.0f} steps/s")
    print(f"CraneEnv (Python), 1 thread: {py_single:9.0f} steps/s  ({py_single / rust:.2f} of Rust)")
    for n in (1, 8, 64):
        vec = CraneVecEnv(n, SCENARIO, threads=args.threads, copy=False)
        steps = max(args.steps // n, 20)
        batch = rng.uniform(-m, m, size=(steps, n, 3))

        def run():
            vec.reset(seed=1)
            t0 = time.perf_counter()
            for a in batch:
                vec.step(a)
            return steps * n / (time.perf_counter() - t0)

        rate = best(run)
        used = min(args.threads, n)
        print(
            f"CraneVecEnv N={n:<3} {used} thread(s): {rate:9.0f} steps/s  "
            f"({rate / used / rust:.2f} of Rust per core)"
        )


if __name__ == "__main__":
    main()
