"""remarl.train / remarl.resume: the CLI's files bit for bit, Ctrl-C and resume, errors."""
import json
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import remarl

ROOT = pathlib.Path(__file__).resolve().parents[2]
CONFIG = ROOT / "examples" / "train" / "smax3m_mappo.json"
SCRATCH = pathlib.Path(os.environ.get("REMARL_TEST_SCRATCH", "/tmp/remarl_python_tests")) / "train"
CLI = os.environ.get("REMARL_TRAIN_BINARY")
# A short run of the 3m MAPPO recipe: 16 copies x 32 steps per update, 25 updates.
SHORT = {"steps": 12800, "seeds": [0], "num_envs": 16, "rollout_length": 32, "eval_every": 2560,
         "eval_episodes": 8, "checkpoint_every": 5, "threads": 1, "progress": "none"}


@pytest.fixture(scope="module")
def scratch():
    shutil.rmtree(SCRATCH, ignore_errors=True)
    SCRATCH.mkdir(parents=True)
    return SCRATCH


def cli_flags(settings):
    out = []
    for k, v in settings.items():
        out += ["--" + k.replace("_", "-"), ",".join(map(str, v)) if isinstance(v, list) else str(v)]
    return out


def assert_same_metrics(a, b):
    assert list(a) == list(b)
    for col in a:
        if col != "wall_seconds":
            np.testing.assert_array_equal(a[col], b[col], err_msg=col)


@pytest.fixture(scope="module")
def cli_run(scratch):
    if not CLI:
        pytest.skip("REMARL_TRAIN_BINARY not set (ctest sets it)")
    out = scratch / "cli"
    subprocess.run([CLI, "--config", str(CONFIG), "--out", str(out)] + cli_flags(SHORT), check=True)
    return remarl.Run(out / "smax-3m" / "mappo" / "seed-0")


def test_train_equals_cli_bit_for_bit(scratch, cli_run):
    run = remarl.train(CONFIG, out=scratch / "py", **SHORT)
    assert isinstance(run, remarl.Run) and run.dir == scratch / "py" / "smax-3m" / "mappo" / "seed-0"
    m = run.metrics
    assert m["env_steps"].dtype == np.float64 and len(m["env_steps"]) == 6 and m["env_steps"][-1] == 12800
    assert_same_metrics(m, cli_run.metrics)
    a, b = run.config, cli_run.config
    assert a.pop("out") != b.pop("out") and a == b
    assert (run.dir / "checkpoints" / "latest.ckpt").is_file()


def test_dict_config_and_several_seeds(scratch, cli_run):
    cfg = json.loads(CONFIG.read_text())
    runs = remarl.train(cfg, out=scratch / "dict", **dict(SHORT, seeds="0-1", steps=2048, eval_every=1024))
    assert [r.dir.name for r in runs] == ["seed-0", "seed-1"]
    assert all(len(r.metrics["env_steps"]) == 3 for r in runs)


CHILD = """
import sys, remarl
remarl.train(sys.argv[1], out=sys.argv[2], **{k: v for k, v in eval(sys.argv[3]).items()})
"""


def test_ctrl_c_writes_a_checkpoint_then_resume_finishes(scratch, cli_run):
    out = scratch / "interrupted"
    settings = dict(SHORT, steps=12800 * 8, eval_every=2560)  # long enough to be interrupted
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(CONFIG), str(out), repr(settings)],
                             stderr=subprocess.PIPE, text=True)
    metrics = out / "smax-3m" / "mappo" / "seed-0" / "metrics.csv"
    deadline = time.time() + 120
    while time.time() < deadline and (not metrics.exists() or len(metrics.read_text().splitlines()) < 3):
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=120)
    assert child.returncode != 0 and "KeyboardInterrupt" in err, err
    assert "stopped by SIGINT" in err, err  # remarl::request_stop: a checkpoint at that update boundary
    run = remarl.Run(out / "smax-3m" / "mappo" / "seed-0")
    assert (run.dir / "checkpoints" / "latest.ckpt").is_file()
    stopped_at = run.metrics["env_steps"]
    assert len(stopped_at) < 41, "the run finished before the interrupt"
    resumed = remarl.resume(run.dir)
    assert resumed.dir == run.dir
    m = run.metrics
    assert len(m["env_steps"]) == 41 and m["env_steps"][-1] == settings["steps"]
    # The same run uninterrupted, from the CLI: identical rows up to the stop (wall time aside);
    # after it the stopped run re-seeded off the checkpoint schedule (docs/training.md), as the CLI does.
    ref = scratch / "uninterrupted"
    subprocess.run([CLI, "--config", str(CONFIG), "--out", str(ref)] + cli_flags(settings), check=True)
    r = remarl.Run(ref / "smax-3m" / "mappo" / "seed-0").metrics
    for col in m:
        if col != "wall_seconds":
            np.testing.assert_array_equal(m[col][:len(stopped_at)], r[col][:len(stopped_at)], err_msg=col)
    np.testing.assert_array_equal(m["env_steps"], r["env_steps"])


def expect_error(fn, *words):
    with pytest.raises(remarl.Error) as e:
        fn()
    for w in words:
        assert w in str(e.value), (w, str(e.value))


def test_train_errors(scratch, cli_run):
    expect_error(lambda: remarl.train({"algo": "mappo", "stepz": 10}), "unknown setting 'stepz'", "steps")
    expect_error(lambda: remarl.train({"algo": "nope"}), "'algo' = \"nope\"")
    expect_error(lambda: remarl.train({"env": "smax:4m", "out": str(scratch / "x")}), "smax:4m")
    expect_error(lambda: remarl.train({"steps": -5}), "'steps'", "out of range")
    expect_error(lambda: remarl.train([1, 2]), "config is a list")
    expect_error(lambda: remarl.train({"steps": object()}), "JSON cannot represent")
    expect_error(lambda: remarl.train(CONFIG, out=scratch / "py", **SHORT), "already holds a run", "remarl.resume")
    bad = scratch / "bad.json"
    bad.write_text("{")
    expect_error(lambda: remarl.train(bad), "not valid JSON")
    expect_error(lambda: remarl.resume(scratch / "nothing_here"), "nothing_here")
    assert "remappo" in remarl.algorithms() and "maddpg" in remarl.algorithms()


def test_load_policy_acts_on_batched_obs(scratch, cli_run):
    policy = remarl.load_policy(scratch / "py" / "smax-3m" / "mappo" / "seed-0")
    assert (policy.env, policy.algo, policy.num_agents, policy.discrete, policy.n_actions) == ("smax:3m", "mappo", 3, True, 8)
    env = remarl.make("smax:3m", num_envs=8, seed=3)
    obs, info = env.reset(seed=3)
    for _ in range(30):
        a = policy.act(obs, info["avail_actions"])
        assert a.shape == (8, 3) and a.dtype == np.int64
        assert np.take_along_axis(info["avail_actions"], a[..., None], axis=2).all()  # masks respected
        np.testing.assert_array_equal(a, policy.act(obs, info["avail_actions"], greedy=True))  # deterministic
        obs, reward, term, trunc, info = env.step(a)
    # Without masks every action counts as available; a mask with one action forces it.
    assert policy.act(obs).shape == (8, 3)
    only = np.zeros((8, 3, 8), bool)
    only[..., 6] = True
    assert (policy.act(obs, only) == 6).all()
    expect_error(lambda: policy.act(obs[:, :2]), "obs has shape (8, 2, 75)", "(num_envs, 3, 75)")
    expect_error(lambda: policy.act(obs.astype(np.int32)), "obs has dtype int32")
    bad = obs.copy()
    bad[1, 1, 1] = np.nan
    expect_error(lambda: policy.act(bad), "non-finite")
    expect_error(lambda: policy.act(obs, only[:, :, :5]), "avail_actions has shape (8, 3, 5)")
    expect_error(lambda: policy.act(obs, np.zeros((8, 3, 8), bool)), "avail_actions[0, 0] has no available action")
    # greedy=False samples from the policy: masks respected, reproducible from load_policy's seed.
    two = np.zeros((8, 3, 8), bool)
    two[..., [1, 6]] = True
    draws = np.stack([policy.act(obs, two, greedy=False) for _ in range(40)])
    assert draws.dtype == np.int64 and np.isin(draws, [1, 6]).all()
    again = remarl.load_policy(scratch / "py" / "smax-3m" / "mappo" / "seed-0")
    np.testing.assert_array_equal(draws, np.stack([again.act(obs, two, greedy=False) for _ in range(40)]))
    other = remarl.load_policy(scratch / "py" / "smax-3m" / "mappo" / "seed-0", seed=1)
    assert not np.array_equal(draws, np.stack([other.act(obs, two, greedy=False) for _ in range(40)]))
    sampled = np.stack([policy.act(obs, info["avail_actions"], greedy=False) for _ in range(40)])
    assert np.take_along_axis(info["avail_actions"][None], sampled[..., None], axis=3).all()
    assert (sampled != policy.act(obs, info["avail_actions"])[None]).any()  # not the greedy actions every time
    expect_error(lambda: remarl.load_policy(scratch), "not a run directory")
