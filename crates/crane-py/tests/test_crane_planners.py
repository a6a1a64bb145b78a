"""The Python package on the built extension: gymnasium's checker, determinism, the vector
env against single envs, a Python policy in the harness, and errors raised from Rust."""

import math

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import crane_planners
from crane_planners import CraneEnv, CraneVecEnv, bench, planner_actions

# Short episodes so that autoreset and truncation happen within a test.
SHORT = ["limits.max_steps=25"]


def random_actions(seed, n, bound, shape=(3,)):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-bound, bound, size=shape) for _ in range(n)]


@pytest.mark.parametrize("layout", ["paper", "extended"])
def test_gymnasium_checker_passes(layout):
    env = CraneEnv("loading_fence", layout=layout, render_mode="rgb_array")
    check_env(env, skip_render_check=False)
    obs, _ = env.reset(seed=1)
    assert obs.shape == ((10,) if layout == "paper" else (17 + 37,))
    assert env.observation_space.contains(obs)


def test_registered_ids_make_the_shipped_scenarios():
    for env_id, scenario in crane_planners.ENV_IDS.items():
        env = gymnasium.make(env_id)
        assert env.unwrapped.scenario == scenario
    env = gymnasium.make("Crane-v0", scenario="unloading_fence", layout="extended")
    assert env.unwrapped.scenario == "unloading_fence"
    vec = gymnasium.make_vec("CraneLoading-Free-v0", num_envs=2)
    assert vec.num_envs == 2


def test_same_seed_and_actions_give_the_same_trajectory():
    def run():
        env = CraneEnv("loading_fence", layout="extended")
        obs, info = env.reset(seed=42)
        out = [obs]
        for a in random_actions(3, 40, env.action_space.high[0]):
            obs, r, term, trunc, info = env.step(a)
            out.append(obs)
            out.append(np.array([r]))
            if term or trunc:
                break
        return np.concatenate(out)

    a, b = run(), run()
    assert np.array_equal(a, b)
    # Another seed, another target.
    env = CraneEnv("loading_fence")
    o1, i1 = env.reset(seed=42)
    o2, i2 = env.reset(seed=43)
    assert i1["target"] != i2["target"]


def test_reset_takes_a_target_and_info_has_the_state():
    env = CraneEnv("loading_free")
    target = (2.0, 7.0, 1.2)
    obs, info = env.reset(seed=0, options={"target": target})
    assert np.allclose(obs[3:6], target, atol=1e-6)
    _, reward, term, trunc, info = env.step(np.zeros(3))
    assert set(info["state"]) >= {
        "swing_x_rad",
        "swing_y_rad",
        "tip_pos",
        "payload_pos",
        "joints",
        "lidar_m",
    }
    assert len(info["reward_terms"]) == 5
    assert math.isclose(sum(info["reward_terms"]), reward, rel_tol=1e-9, abs_tol=1e-9)
    assert info["outcome"] is None and not term and not trunc


def test_truncation_and_rendering():
    env = CraneEnv("loading_free", overrides=SHORT, render_mode="rgb_array")
    env.reset(seed=5)
    frame0 = env.render()
    assert frame0.shape == (320, 640, 3) and frame0.dtype == np.uint8
    # Not blank: the crane (orange) and the rope (blue) are drawn.
    assert (np.abs(frame0.astype(int) - frame0[0, 0]).sum(axis=2) > 0).sum() > 500
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(np.array([0.1, 0.1, 0.1]))
        steps += 1
        if term or trunc:
            break
    assert steps <= 25
    assert info["outcome"] in crane_planners.OUTCOMES
    assert not np.array_equal(env.render(), frame0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_vector_env_matches_single_envs_for_any_thread_count():
    n, steps, seed = 3, 60, 11
    actions = random_actions(8, steps, 0.3, shape=(n, 3))

    def vec_run(threads):
        v = CraneVecEnv(n, "loading_fence", overrides=SHORT, threads=threads)
        obs, _ = v.reset(seed=seed)
        out = [obs]
        for a in actions:
            obs, r, term, trunc, info = v.step(a)
            out += [obs, r[:, None].astype(np.float32), term[:, None], trunc[:, None]]
        return out

    one, two = vec_run(1), vec_run(2)
    assert all(np.array_equal(a, b) for a, b in zip(one, two))
    # Each sub-env against a single env seeded seed + i, with next-step autoreset.
    for i in range(n):
        env = CraneEnv("loading_fence", overrides=SHORT)
        obs, _ = env.reset(seed=seed + i)
        assert np.array_equal(one[0][i], obs)
        done = False
        resets = 0
        for k, a in enumerate(actions):
            if done:
                obs, _ = env.reset()
                r, term, trunc = 0.0, False, False
                resets += 1
            else:
                obs, r, term, trunc, _ = env.step(a[i])
            done = term or trunc
            got = one[1 + 4 * k : 5 + 4 * k]
            assert np.array_equal(got[0][i], obs), (i, k)
            assert got[1][i, 0] == np.float32(r)
            assert bool(got[2][i, 0]) == term and bool(got[3][i, 0]) == trunc
        assert resets >= 2


def test_a_python_policy_replaying_rrt_track_gets_its_outcome():
    actions, outcome = planner_actions("loading_free", "rrt-track", episode=0)
    assert len(actions) > 10

    class Replay:
        def __init__(self):
            self.k = 0

        def reset(self):
            self.k = 0

        def __call__(self, obs):
            a = actions[self.k] if self.k < len(actions) else np.zeros(3)
            self.k += 1
            return a

    res = bench("loading_free", ["rrt-track"], Replay(), episodes=1, policy_name="replay")
    rows = {r["planner"]: r for r in res.episodes}
    rust, py = rows["rrt-track"], rows["replay"]
    assert rust["outcome"] == py["outcome"] == outcome
    for col in [
        "target_x_m",
        "target_y_m",
        "reached",
        "set_down",
        "touchdown_time_s",
        "set_down_error_m",
        "steps",
        "time_s",
        "path_m",
        "max_swing_deg",
        "rms_swing_deg",
        "final_error_m",
    ]:
        assert rust[col] == py[col], col


def test_bench_writes_the_harness_tables(tmp_path):
    res = bench(
        "loading_free",
        ["direct-mpc"],
        lambda obs: np.zeros(3),
        episodes=2,
        out=tmp_path,
    )
    assert (tmp_path / "episodes.csv").read_text() == res.episodes_csv
    assert (tmp_path / "summary.csv").read_text() == res.summary_csv
    names = sorted({r["planner"] for r in res.episodes})
    assert names == ["direct-mpc", "python"]
    hold = [r for r in res.summary if r["planner"] == "python"][0]
    assert hold["success_rate"] == 0.0


def test_bad_arguments_raise_with_the_rust_message():
    with pytest.raises(FileNotFoundError, match="no/such.toml"):
        CraneEnv("no/such.toml")
    with pytest.raises(ValueError, match="not_a_scenario"):
        CraneEnv("not_a_scenario")
    with pytest.raises(ValueError, match="layout"):
        CraneEnv("loading_free", layout="pixels")
    with pytest.raises(ValueError, match="no_such_field"):
        CraneEnv("loading_free", overrides=["limits.no_such_field=1"])
    env = CraneEnv("loading_free")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(4))
    with pytest.raises(ValueError, match="not finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))
    vec = CraneVecEnv(2, "loading_free")
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="not finite"):
        vec.step(np.array([[0.0, 0.0, 0.0], [0.0, np.inf, 0.0]]))
    with pytest.raises(ValueError, match="no-such-planner"):
        bench("loading_free", ["no-such-planner"], episodes=1)

    def broken(obs):
        raise KeyError("policy failed")

    with pytest.raises(KeyError, match="policy failed"):
        bench("loading_free", policy=broken, episodes=1)


def test_same_step_autoreset_gives_the_final_and_the_next_observation():
    n, seed = 2, 3
    actions = random_actions(9, 60, 0.3, shape=(n, 3))
    v = CraneVecEnv(n, "loading_free", overrides=SHORT, autoreset_mode="SameStep")
    obs, _ = v.reset(seed=seed)
    singles = [CraneEnv("loading_free", overrides=SHORT) for _ in range(n)]
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=seed + i)
        assert np.array_equal(obs[i], o)
    ended = 0
    for a in actions:
        obs, r, term, trunc, info = v.step(a)
        for i, env in enumerate(singles):
            o, ri, ti, tri, _ = env.step(a[i])
            assert ri == r[i] and ti == term[i] and tri == trunc[i]
            if ti or tri:
                ended += 1
                assert info["_final_obs"][i]
                assert np.array_equal(info["final_obs"][i], o)
                o, _ = env.reset()
            assert np.array_equal(obs[i], o)
    assert ended >= 2
