"""remarl.make / remarl.parallel_env: shapes and dtypes for every task, seeds, auto-reset, errors."""
import numpy as np
import pytest

import remarl

NAMES = remarl.env_names()


def random_actions(env, rng, info):
    """Uniform valid actions for every copy and agent (no per-agent loop)."""
    if env.discrete:
        avail = info["avail_actions"]
        return np.argmax(rng.random(avail.shape) * avail, axis=2)
    return rng.uniform(-1, 1, (env.num_envs, env.num_agents, env.act_dim)).astype(np.float32)


def test_names_cover_both_families():
    assert "smax:3m" in NAMES and "meetup" in NAMES
    assert any(n.startswith("smax:smacv2") for n in NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_shapes_and_dtypes(name):
    E = 3
    env = remarl.make(name, num_envs=E, seed=1)
    assert (env.num_envs, env.name) == (E, name)
    N, D, S = env.num_agents, env.obs_dim, env.state_dim
    assert N >= 1 and D >= 1 and S >= 1
    obs, info = env.reset(seed=2)
    assert obs.shape == (E, N, D) and obs.dtype == np.float32
    assert info["state"].shape == (E, S) and info["state"].dtype == np.float32
    assert info["agent_active"].shape == (E, N) and info["agent_active"].dtype == np.bool_
    if env.discrete:
        assert env.act_dim is None and env.n_actions >= 2
        assert info["avail_actions"].shape == (E, N, env.n_actions)
        assert info["avail_actions"].dtype == np.bool_
        assert info["avail_actions"].any(axis=2).all()
        assert env.single_action_space.n == env.n_actions
    else:
        assert env.n_actions is None and env.act_dim >= 1 and "avail_actions" not in info
        sp = env.single_action_space
        assert sp.shape == (env.act_dim,) and sp.dtype == np.float32 and (sp.low == -1).all() and (sp.high == 1).all()
    rng = np.random.default_rng(0)
    for _ in range(3):
        obs, reward, term, trunc, info = env.step(random_actions(env, rng, info))
        assert obs.shape == (E, N, D) and obs.dtype == np.float32
        assert reward.shape == (E,) and reward.dtype == np.float32
        assert term.shape == (E,) and term.dtype == np.bool_
        assert trunc.shape == (E,) and trunc.dtype == np.bool_
        assert info["final_obs"].shape == (E, N, D) and info["final_obs"].dtype == np.float32
        assert info["final_state"].shape == (E, S)
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
        assert ("won" in info) == name.startswith("smax:")
        if "won" in info:
            assert info["won"].shape == (E,) and info["won"].dtype == np.bool_
    assert env.state().shape == (E, S)


def run(env, steps, seed):
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(random_actions(env, rng, info))
        out += [obs, reward, term, info["state"]]
    return out


@pytest.mark.parametrize("name", ["smax:3m", "smax:2s3z", "mujoco:HalfCheetah-2x3"])
def test_seeds_reproducible(name):
    if name not in NAMES:
        pytest.skip("built without MuJoCo")
    a = run(remarl.make(name, num_envs=4, seed=0), 30, 5)
    b = run(remarl.make(name, num_envs=4, seed=9, threads=2), 30, 5)  # reset(seed) decides, not make's seed
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    c = run(remarl.make(name, num_envs=4, seed=0), 30, 6)
    assert not np.array_equal(a[-4], c[-4])


def test_reset_without_seed_is_reproducible_from_make_seed():
    e1, e2 = remarl.make("smax:3m", 2, seed=3), remarl.make("smax:3m", 2, seed=3)
    o1, _ = e1.reset()
    o2, _ = e2.reset()
    np.testing.assert_array_equal(o1, o2)
    o1b, _ = e1.reset()
    assert not np.array_equal(o1, o1b)  # the next seed of the stream, not the same episode again


def test_auto_reset_and_final_obs():
    env = remarl.make("smax:3m", num_envs=8, seed=0)
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=0)
    ended = 0
    for _ in range(400):
        prev = obs
        obs, reward, term, trunc, info = env.step(random_actions(env, rng, info))
        done = term | trunc
        np.testing.assert_array_equal(info["final_obs"][~done], obs[~done])
        if done.any():
            ended += int(done.sum())
            assert not np.array_equal(info["final_obs"][done], obs[done])
            assert (info["won"] <= done).all()
    assert ended > 0


def test_arrays_are_copies():
    env = remarl.make("smax:3m", num_envs=2, seed=0)
    obs, info = env.reset(seed=0)
    keep = obs.copy()
    env.step(np.argmax(info["avail_actions"], axis=2))
    np.testing.assert_array_equal(obs, keep)


def test_meetup_rewards_match_closed_form():
    env = remarl.make("meetup", num_envs=2)
    theta_ne = np.arctan2(2.0, 3.0), np.arctan2(-2.0, -3.0)
    a = np.array([[[theta_ne[0] / np.pi], [theta_ne[1] / np.pi]], [[0.0], [0.0]]], dtype=np.float32)
    _, reward, term, _, _ = env.step(a)
    assert term.all()
    assert abs(reward[0]) < 1e-5  # the Nash equilibrium: J_1 = J_2 = 0
    # both move along +x: J_1 = (4 - 0, 2)/|.| . (1, 0) - 1, J_2 = (1 - 3, -2)/|.| . (1, 0) - 1
    j1 = 4 / np.hypot(4, 2) - 1
    j2 = -2 / np.hypot(2, 2) - 1
    assert reward[1] == pytest.approx(j1 + j2, abs=1e-5)


# ---- errors: remarl.Error (a ValueError) naming the field ---------------------------------------

def expect_error(fn, *words):
    with pytest.raises(remarl.Error) as e:
        fn()
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    assert isinstance(e.value, ValueError)


def test_bad_discrete_actions():
    env = remarl.make("smax:3m", num_envs=4, seed=0)
    _, info = env.reset(seed=0)
    good = np.argmax(info["avail_actions"], axis=2)
    expect_error(lambda: env.step(good[:, :2]), "actions has shape (4, 2)", "expected (4, 3)")
    expect_error(lambda: env.step(good[None]), "actions has shape (1, 4, 3)")
    expect_error(lambda: env.step(good.astype(np.float32)), "actions has dtype float32", "integer")
    expect_error(lambda: env.step(np.full((4, 3), 8)), "actions[0, 0] = 8 is out of range", "0..7")
    bad = good.copy()
    bad[2, 1] = -1
    expect_error(lambda: env.step(bad), "actions[2, 1] = -1 is out of range")
    unavailable = np.argwhere(~info["avail_actions"])
    e, i, a = unavailable[0]
    bad = good.copy()
    bad[e, i] = a
    expect_error(lambda: env.step(bad), f"actions[{e}, {i}] = {a} is not available", "avail_actions")
    expect_error(lambda: env.step("left"), "actions has shape ()")
    expect_error(lambda: env.step(object()), "actions")
    env.step(good.tolist())  # a nested list of ints is converted


def test_bad_continuous_actions():
    env = remarl.make("meetup", num_envs=2)
    expect_error(lambda: env.step(np.zeros((2, 2), np.float32)), "actions has shape (2, 2)", "(2, 2, 1)")
    expect_error(lambda: env.step(np.zeros((2, 2, 1), np.int64)), "actions has dtype int64", "float32")
    a = np.zeros((2, 2, 1), np.float32)
    a[1, 0, 0] = np.nan
    expect_error(lambda: env.step(a), "actions[1, 0, 0] = nan is not finite")
    a[1, 0, 0] = np.inf
    expect_error(lambda: env.step(a), "actions[1, 0, 0] = inf is not finite")


def test_bad_make_and_reset_arguments():
    expect_error(lambda: remarl.make("smax:4m"), "unknown smax task", "smax:3m")
    expect_error(lambda: remarl.make("gym:CartPole"), "unknown environment family 'gym'", "meetup")
    expect_error(lambda: remarl.make("smax:3m", num_envs=0), "num_envs = 0")
    expect_error(lambda: remarl.make("smax:3m", threads=0), "threads = 0")
    expect_error(lambda: remarl.make("smax:3m", seed=-1), "seed = -1")
    env = remarl.make("smax:3m")
    expect_error(lambda: env.reset(seed=-3), "seed = -3")
    expect_error(lambda: env.reset(seed=2**64), "seed = ")
    expect_error(lambda: env.reset(seed="0"), "seed = '0'")
    expect_error(lambda: env.reset(seed=True), "seed = True")


# ---- the PettingZoo-style single-copy view -------------------------------------------------------

def test_parallel_env_api():
    pz = remarl.parallel_env("smax:3m", seed=0)
    assert pz.possible_agents == ["agent_0", "agent_1", "agent_2"]
    obs, infos = pz.reset(seed=4)
    assert pz.agents == pz.possible_agents and set(obs) == set(infos) == set(pz.agents)
    space = pz.observation_space("agent_0")
    assert space.shape == (75,) and space.dtype == np.float32 and obs["agent_0"] in space
    assert pz.action_space("agent_1").n == 8
    assert pz.state().shape == (72,) and pz.state_space.shape == (72,)
    steps, done = 0, False
    while not done:
        actions = {a: pz.action_space(a).sample(mask=infos[a]["action_mask"]) for a in pz.agents}
        obs, rewards, terms, truncs, infos = pz.step(actions)
        assert set(rewards) == set(terms) == set(truncs) == set(pz.possible_agents)
        assert all(isinstance(r, float) for r in rewards.values())
        done = any(terms.values()) or any(truncs.values())
        steps += 1
    assert pz.agents == [] and "won" in infos["agent_0"] and steps > 1
    expect_error(lambda: pz.step(actions), "reset")
    pz.reset()
    expect_error(lambda: pz.step({"agent_0": 0}), "missing ['agent_1', 'agent_2']")
    expect_error(lambda: pz.step({a: 1.5 for a in pz.agents}), "actions['agent_0']")
    expect_error(lambda: pz.action_space("agent_9"), "unknown agent 'agent_9'")


def test_parallel_env_matches_batched_env():
    pz = remarl.parallel_env("smax:2s3z")
    env = remarl.make("smax:2s3z", num_envs=1)
    o1, i1 = pz.reset(seed=7)
    o2, i2 = env.reset(seed=7)
    for t in range(20):
        a = np.argmax(i2["avail_actions"], axis=2)
        np.testing.assert_array_equal(np.stack([o1[x] for x in pz.possible_agents]), o2[0])
        o1, r1, te1, tr1, i1 = pz.step({x: int(a[0, k]) for k, x in enumerate(pz.possible_agents)})
        o2, r2, te2, tr2, i2 = env.step(a)
        assert r1["agent_0"] == r2[0]
        if te2[0] or tr2[0]:
            break


def test_parallel_env_continuous_spaces():
    pz = remarl.parallel_env("meetup")
    obs, _ = pz.reset()
    sp = pz.action_space("agent_0")
    assert sp.shape == (1,) and sp.low[0] == -1 and sp.high[0] == 1
    obs, rewards, terms, _, _ = pz.step({a: sp.sample() for a in pz.agents})
    assert all(terms.values()) and pz.agents == []
