"""User-facing errors and noise (issue 15): quiet pybullet, step before reset, did-you-mean
suggestions, non-finite observations given to guides."""

import os
import pickle
import subprocess
import sys
import tempfile
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import rllg_envs
from rllg_envs import FunctionGuide, UnknownGuideError, UnknownTaskError, make_guide

from conftest import ALL_TASKS

BULLET_TASKS = ("RLLG/PointCircle-v0", "RLLG/PointReach-v0")


# --- 1. pybullet is quiet ---------------------------------------------------------------------
def _run(code: str) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    # Run outside the clone: `python -c` puts the current directory first on sys.path, which
    # from the clone's root would test the source tree, not the installed package.
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=120, env=env, cwd=tempfile.gettempdir())


def test_pybullet_envs_print_nothing_and_exit_cleanly_unclosed():
    proc = _run(
        f"""
        import builtins
        import gymnasium as gym
        import rllg_envs

        print("user output before", flush=True)
        envs = []
        for task in {BULLET_TASKS!r}:
            for make in (gym.make, lambda t: gym.make(t).unwrapped):
                env = make(task)
                env.reset(seed=0)
                env.step(env.action_space.sample())
                envs.append(env)

        class Cycle:  # collected late at shutdown, when module globals may be gone
            pass

        c = Cycle()
        c.self, c.envs = c, envs
        builtins._rllg_test_envs = [gym.make({BULLET_TASKS[0]!r})]
        print("user output after")
        """
    )
    assert proc.returncode == 0, proc.stderr
    assert "argv[0]" not in proc.stdout
    assert "build time" not in proc.stderr
    assert "Exception ignored" not in proc.stderr, proc.stderr
    assert proc.stdout.split() == ["user", "output", "before", "user", "output", "after"]
    assert proc.stderr == ""


def test_quiet_fds_restores_the_fds_on_error(capfd):
    from rllg_envs.envs._pybullet import quiet_fds

    print("before", flush=True)
    with pytest.raises(ZeroDivisionError):
        with quiet_fds():
            os.write(1, b"hidden stdout\n")
            os.write(2, b"hidden stderr\n")
            1 / 0
    os.write(1, b"after\n")
    os.write(2, b"after err\n")
    out, err = capfd.readouterr()
    assert out == "before\nafter\n"
    assert err == "after err\n"


@pytest.mark.parametrize("task", BULLET_TASKS)
def test_bullet_close_is_idempotent_and_del_is_silent(task, capfd):
    import gc

    env = gym.make(task)
    env.reset(seed=0)
    client = env.unwrapped._world.bc
    env.close()
    env.close()
    client.disconnect()  # already disconnected: no error
    other = gym.make(task).unwrapped
    other.reset(seed=0)
    del other
    gc.collect()
    out, err = capfd.readouterr()
    assert "argv[0]" not in out and "Exception ignored" not in err


# --- 2. step before reset ---------------------------------------------------------------------
@pytest.mark.parametrize("task", ALL_TASKS)
def test_step_before_reset_raises_on_every_task(task):
    env = gym.make(task).unwrapped
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    with pytest.raises(RuntimeError, match=r"call reset\(\) first") as first:
        env.step(action)
    assert task in str(first.value)
    # A pickled env that was never reset needs a reset too.
    clone = pickle.loads(pickle.dumps(env))
    with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
        clone.step(action)
    clone.close()
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(action)
    assert env.observation_space.contains(obs) and np.isfinite(reward) and "cost" in info
    # ... and a pickled env mid-episode continues without one.
    clone = pickle.loads(pickle.dumps(env))
    clone.step(action)
    clone.close()
    env.close()


def test_step_before_reset_is_still_caught_by_gym_make():
    env = gym.make("RLLG/SafeCartpole-v0")
    with pytest.raises(gym.error.ResetNeeded):
        env.step(np.zeros(1, dtype=np.float32))
    env.close()


# --- 3. did you mean ----------------------------------------------------------------------------
def test_unknown_task_suggests_the_close_id():
    with pytest.raises(UnknownTaskError) as err:
        make_guide("RLLG/SafeCartPole-v0")
    msg = str(err.value)
    assert "did you mean 'RLLG/SafeCartpole-v0'?" in msg
    assert msg.startswith("unknown RLLG task 'RLLG/SafeCartPole-v0'")  # not wrapped in KeyError's quotes
    assert isinstance(err.value, KeyError)
    with pytest.raises(KeyError, match="did you mean 'RLLG/PointMass-v0'"):
        rllg_envs.task_spec("PointMass-v0")
    with pytest.raises(UnknownTaskError) as err:
        rllg_envs.task_spec("something else entirely")
    assert "did you mean" not in str(err.value)


def test_unknown_guide_suggests_the_close_name():
    with pytest.raises(UnknownGuideError) as err:
        make_guide("RLLG/SafeCartpole-v0", "Default")
    msg = str(err.value)
    assert "did you mean 'default'?" in msg
    assert msg.startswith("make_guide: task RLLG/SafeCartpole-v0 has no guide 'Default'")
    assert isinstance(err.value, KeyError)
    with pytest.raises(UnknownGuideError, match="did you mean 'default'") as err:
        gym.make("RLLG/SafeCartpole-v0", guide="defualt")
    # gym.make's message names the argument the user gave, not make_guide
    assert str(err.value).startswith("RLLG/SafeCartpole-v0: guide='defualt': task RLLG/SafeCartpole-v0 has no guide")


@pytest.mark.parametrize("task, typo, hint", [("RLLG/SafeCartpole-v0", "gudie", "guide"),
                                               ("RLLG/BallInCup-v0", "strat", "start")])
def test_a_misspelt_env_keyword_names_the_accepted_ones(task, typo, hint):
    with pytest.raises(TypeError) as err:
        gym.make(task, **{typo: None})
    msg = str(err.value)
    assert f"{task}: unknown keyword argument(s) ['{typo}']; did you mean '{hint}'?" in msg
    assert "_build" not in msg and "'render_mode'" in msg


@pytest.mark.parametrize("obs", ["abc", [[0.0, 1.0], [2.0]], ["0.5", "1", "0", "0"], [0.5 + 3j, 1, 0, 0],
                                 np.zeros(4, dtype="datetime64[D]"), [None, 1.0, 0.0, 0.0]])
def test_a_guide_names_itself_on_an_observation_that_is_not_numbers(obs):
    """float32 would read "0.5" as 0.5, drop 3j and read dates as day counts: each is refused."""
    with pytest.raises(TypeError, match=r"point_mass_guide\.action: expected an observation array of real numbers"):
        make_guide("RLLG/PointMass-v0").action(obs)


def test_sibling_lookups_suggest_too():
    with pytest.raises(KeyError) as err:
        rllg_envs.reference_scores("RLLG/pointmass-v0")
    assert isinstance(err.value, UnknownTaskError)
    assert str(err.value).startswith("no reference scores for 'RLLG/pointmass-v0'; did you mean 'RLLG/PointMass-v0'?")
    with pytest.raises(KeyError) as err:
        rllg_envs.normalize_score("RLLG/PointMass-v0", 1.0, high="SAC")
    assert str(err.value).startswith("RLLG/PointMass-v0: unknown reference 'SAC'; did you mean 'sac'?")
    with pytest.raises(TypeError, match="did you mean 'noise'"):
        make_guide("RLLG/PointMass-v0", quality={"nois": 0.1})


# --- 4. non-finite observations ---------------------------------------------------------------
@pytest.mark.parametrize("task", ALL_TASKS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_guides_reject_non_finite_observations(task, bad):
    guide = make_guide(task)
    obs = np.zeros(guide.obs_dim, dtype=np.float32)
    obs[1] = bad
    for method in (guide.action, guide.confidence, guide):
        with pytest.raises(ValueError, match=rf"{guide.name}\..*not finite at columns \[1\]"):
            method(obs)
    batch = np.zeros((4, guide.obs_dim), dtype=np.float32)
    batch[2, 0] = batch[3, guide.obs_dim - 1] = bad
    with pytest.raises(ValueError, match=rf"2 of 4 rows \[2, 3\], columns \[0, {guide.obs_dim - 1}\]"):
        guide.action(batch)


def test_user_guides_and_degraded_guides_reject_nan_too():
    calls = []

    def act(obs):
        calls.append(obs)
        return np.zeros((len(obs), 1), dtype=np.float32)

    def lam(obs):
        calls.append(obs)
        return np.ones(len(obs), dtype=np.float32)

    mine = FunctionGuide(act, lam, obs_dim=3, action_dim=1, name="mine")
    with pytest.raises(ValueError, match=r"mine\.confidence: .*not finite"):
        mine.confidence([0.0, float("nan"), 0.0])
    assert calls == []  # the user's functions never see the NaN
    degraded = rllg_envs.degrade(mine, noise=0.1)
    with pytest.raises(ValueError, match=r"mine_degraded\.action: .*not finite"):
        degraded.action([[0.0, 0.0, float("inf")]])
    assert mine([0.0, 1.0, 2.0])[1] == 1.0  # finite input still works


def _cartpole_guide(action_fn, confidence_fn):
    return FunctionGuide(action_fn, confidence_fn, obs_dim=5, action_dim=1, name="mine")


def _toward_centre(obs):
    return -np.sign(obs[:, :1]).astype(np.float32)


def _far_from_centre(obs):
    return (np.abs(obs[:, 0]) >= 0.2).astype(np.float32)


@pytest.mark.parametrize("action_fn, confidence_fn, message", [
    (lambda o: -3 * np.sign(o[:, :1]), _far_from_centre, r"mine\.\w+: guide actions must be finite and inside "
                                                          r"\[-1, 1\]; 1 of 1 rows are not, e\.g\. row 0: \[-3\.0\]"),
    (lambda o: -np.sign(o[:, 0]), _far_from_centre, r"mine\.\w+: the guide's actions of a batch of 1 must have "
                                                    r"shape \(1, 1\), got \(1,\)"),
    (_toward_centre, lambda o: 10 * np.abs(o[:, 0]) + 1, r"mine\.\w+: λ must be in \[0, 1\]"),
    (_toward_centre, lambda o: np.full(len(o), np.nan), r"mine\.\w+: λ must be in \[0, 1\]"),
    (_toward_centre, lambda o: np.ones((len(o), 1)), r"mine\.\w+: λ of a batch of 1 must have shape \(1,\), "
                                                     r"got \(1, 1\)"),
])
def test_a_user_guide_with_wrong_outputs_is_an_error_not_a_broadcast(action_fn, confidence_fn, message):
    guide = _cartpole_guide(action_fn, confidence_fn)
    obs = np.array([0.5, 1.0, 0.0, 0.0, 0.0], dtype=np.float32)
    with pytest.raises(ValueError, match=message):
        guide(obs)
    with pytest.raises(ValueError, match=message):
        env = gym.make("RLLG/SafeCartpole-v0", guide=guide)
        env.reset(seed=0)
        for _ in range(100):  # the cart leaves |x| < 0.2 within these steps
            env.step(np.ones(1, dtype=np.float32))
    good = _cartpole_guide(_toward_centre, _far_from_centre)
    action, lam = good(np.stack([obs, -obs]))
    assert action.tolist() == [[-1.0], [1.0]] and lam.tolist() == [1.0, 1.0]


@pytest.mark.parametrize("knobs, error, message", [
    ({"soft_lambda": float("inf")}, ValueError, "soft_lambda is a ramp width and must be finite and > 0, got inf"),
    ({"noise": 0.1, "seed": 1.7}, ValueError, "seed must be an integer, got 1.7"),
    ({"soft_lambda": True}, TypeError, "soft_lambda must be a number, got True"),  # not a width of 1
    ({"soft_lambda": "0.1"}, TypeError, "soft_lambda must be a number, got '0.1'"),
    ({"noise": None}, TypeError, "noise must be a number, got None"),
    ({"bias": "0.1"}, TypeError, "bias must be a number or 1 numbers, got '0.1'"),
    ({"bias": [0.1, 0.2, 0.3]}, ValueError, r"bias must be a number or one per action dimension, shape \(1,\); "
                                            r"got shape \(3,\)"),
])
def test_guide_quality_knobs_refuse_values_that_change_their_meaning(knobs, error, message):
    with pytest.raises(error, match=r"degrade\(safe_cartpole_guide\): " + message):
        make_guide("RLLG/SafeCartpole-v0", quality=knobs)


def test_guide_noise_is_the_same_for_equal_observations():
    """-0.0 == 0.0, so the noise field (a hash of the bits) must not tell them apart."""
    guide = make_guide("RLLG/SafeCartpole-v0", quality={"noise": 0.5})
    plus, minus = np.array([0.5, 1, 0, 0, 0], np.float32), np.array([0.5, 1, -0.0, 0, 0], np.float32)
    assert guide.action(plus).tolist() == guide.action(minus).tolist()
    assert guide.action(plus).tolist() != guide.action(plus + np.float32(1e-3)).tolist()


def test_an_env_refuses_a_guide_made_for_another_task():
    """Ball-in-Cup and Point-Circle share their dimensions (8, 2): only the task says which is which."""
    with pytest.raises(ValueError, match=r"RLLG/PointCircle-v0: guide ball_in_cup_guide was made for "
                                         r"RLLG/BallInCup-v0, not this task"):
        gym.make("RLLG/PointCircle-v0", guide=make_guide("RLLG/BallInCup-v0")).reset(seed=0)
    degraded = make_guide("RLLG/BallInCup-v0", quality={"noise": 0.1})
    with pytest.raises(ValueError, match="was made for RLLG/BallInCup-v0"):
        gym.make("RLLG/PointCircle-v0", guide=degraded).reset(seed=0)
    # Its own task, the task's variants and a user's guide with the right dimensions are fine.
    assert make_guide("RLLG/BallInCupStockStart-v0").task_id == "RLLG/BallInCup-v0"
    for task, guide in [("RLLG/BallInCup-v0", make_guide("RLLG/BallInCupStockStart-v0")),
                        ("RLLG/BallInCupStockStart-v0", degraded),
                        ("RLLG/PointCircle-v0", FunctionGuide(_two_zero_actions, _always_trusted, 8, 2))]:
        _, info = gym.make(task, guide=guide).reset(seed=0)
        assert info["guide_action"].tolist() == guide.action(_).tolist()


def _two_zero_actions(obs):
    return np.zeros((len(obs), 2), np.float32)


def _always_trusted(obs):
    return np.ones(len(obs), np.float32)


def _minus_five(obs):
    return np.full(len(obs), -5.0, np.float32)


def _column_actions(obs):
    return np.zeros(len(obs), np.float32)  # (N,): a broadcast waiting to happen


def test_a_composite_checks_each_part_under_its_name():
    """The max over the parts would hide a part's λ of -5; a part's wrong shape names the part."""
    cartpole = make_guide("RLLG/SafeCartpole-v0")
    obs = np.array([0.5, 1, 0, 0, 0], np.float32)
    bad_lambda = rllg_envs.CompositeGuide([cartpole, FunctionGuide(_column_actions, _minus_five, 5, 1, "minus_five")])
    with pytest.raises(ValueError, match=r"minus_five\.confidence: λ must be in \[0, 1\]"):
        bad_lambda.confidence(obs)
    bad_shape = rllg_envs.CompositeGuide([cartpole, FunctionGuide(_column_actions, _always_trusted, 5, 1, "flat")])
    with pytest.raises(ValueError, match=r"flat\.action: the guide's actions of a batch of 1 must have shape \(1, 1\)"):
        bad_shape.action(obs)
    assert rllg_envs.CompositeGuide([cartpole, cartpole]).task_id == "RLLG/SafeCartpole-v0"
    assert rllg_envs.CompositeGuide([cartpole, bad_lambda.guides[1]]).task_id is None


@pytest.fixture
def shipped_weights(tmp_path):
    from rllg_envs.guides.trained import WEIGHTS_DIR

    copy = tmp_path / "weights"
    copy.mkdir()
    for f in WEIGHTS_DIR.iterdir():
        copy.joinpath(f.name).write_bytes(f.read_bytes())
    return copy


@pytest.mark.parametrize("section, key, value, message", [
    ("use", "confidence", "point_mass", "use.confidence is 'point_mass', this release's code expects 'ball_in_cup'"),
    ("use", "confidence", "ball_in_cup_margin", "names confidence function 'ball_in_cup_margin', not one of the tasks' λ"),
    ("use", "action_scale", [-1.0, 1.0], r"use.action_scale is \(-1.0, 1.0\), this release's code expects None"),
    ("use", "action_scale", "12", "use.action_scale must be null or a list of numbers, got '12'"),
    ("architecture", "activation", "tanh", "architecture.activation is 'tanh', this release's code expects 'relu'"),
    ("serves", "id", "RLLG/PointCircle-v0", "serves.id is 'RLLG/PointCircle-v0', this release's code expects "
                                            "'RLLG/BallInCup-v0'"),
])
def test_an_edited_manifest_entry_is_refused_though_the_weights_hash_matches(shipped_weights, section, key, value,
                                                                             message):
    """The sha256 covers the .npz only; the entry's λ, action scale, activation and task are the code's."""
    import json

    from rllg_envs.guides.trained import GuideWeightsError, load_guide

    assert load_guide("ball_in_cup", shipped_weights).task_id == "RLLG/BallInCup-v0"
    manifest = json.loads((shipped_weights / "manifest.json").read_text())
    manifest["ball_in_cup.npz"][section][key] = value
    (shipped_weights / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(GuideWeightsError, match=r"manifest's entry for .*ball_in_cup\.npz.*" + message):
        load_guide("ball_in_cup", shipped_weights)


def test_an_mlp_guide_checks_its_layers_when_built():
    from rllg_envs.guides.trained import MLPPolicyGuide

    unchained = [(np.zeros((8, 64)), np.zeros(64)), (np.zeros((32, 4)), np.zeros(4))]
    with pytest.raises(ValueError, match=r"mine: layer 1 must be a 2-d w \(64, out\) and b \(out,\) to chain, got w \(32, 4\)"):
        MLPPolicyGuide(unchained, _always_trusted, name="mine")
    with pytest.raises(ValueError, match="mine: layer 0 holds NaN or inf values"):
        MLPPolicyGuide([(np.zeros((8, 4)), np.full(4, np.nan))], _always_trusted, name="mine")
    with pytest.raises(ValueError, match=r"mine: action_scale must be in \(0, 1\] per dimension, got \[0.0, 1.0\]"):
        MLPPolicyGuide([(np.zeros((8, 4)), np.zeros(4))], _always_trusted, action_scale=[0.0, 1.0], name="mine")


@pytest.mark.parametrize("task", ALL_TASKS)
def test_a_closed_env_says_so_on_reset_and_step(task):
    env = gym.make(task)
    env.reset(seed=0)
    env.close()
    closed = env.unwrapped._is_closed()
    if not closed:  # Point-Fall holds no simulator: closing it frees nothing and it stays usable
        assert task == "RLLG/PointFall-v0"
        env.step(env.action_space.sample())
        return
    with pytest.raises(RuntimeError, match=rf"{task}: step\(\) on a closed env; make a new one"):
        env.unwrapped.step(np.zeros(env.action_space.shape, dtype=np.float32))
    with pytest.raises(RuntimeError, match=rf"{task}: reset\(\) on a closed env; make a new one"):
        env.unwrapped.reset(seed=0)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_envs_feed_guides_finite_observations(task):
    env = gym.make(task)
    guide = env.unwrapped.guide
    obs, info = env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(50):
        obs, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        assert np.isfinite(obs).all() and np.isfinite(info["lambda"])
        if guide is not None:
            guide(obs)  # the checked API accepts every observation the env produces
        if terminated or truncated:
            obs, info = env.reset()
    env.close()


TRITON_AFTER_MESA = """
import gymnasium as gym
import torch
import rllg_envs
env = gym.make("RLLG/SafeCartpole-v0")
env.reset(seed=0)
torch.optim.Adam([torch.zeros(3, requires_grad=True)])  # loads torch._dynamo, hence triton
print("ok")
"""


def test_an_optimizer_after_a_dm_control_env_does_not_crash():
    # PyPI's CUDA build of torch (what pip installs on Python 3.10 and 3.12 here) ships
    # triton, whose LLVM segfaulted the process when loaded after Mesa's (dm_control, EGL).
    import importlib.util

    if importlib.util.find_spec("triton") is None:
        pytest.skip("triton is not installed (torch's CPU build): the crash cannot happen here")
    env = {**os.environ, "MUJOCO_GL": "egl"}
    result = subprocess.run([sys.executable, "-c", TRITON_AFTER_MESA], capture_output=True, text=True, env=env,
                            timeout=300, cwd=tempfile.gettempdir())
    assert result.returncode == 0 and result.stdout.strip().endswith("ok"), (result.returncode, result.stderr[-2000:])


@pytest.mark.parametrize("task", ALL_TASKS)
def test_guides_take_an_empty_batch(task):
    guide = make_guide(task)
    action, lam = guide(np.zeros((0, guide.obs_dim), np.float32))
    assert action.shape == (0, guide.action_dim) and lam.shape == (0,)


def test_rollouts_refuse_zero_episodes():
    from rllg_envs.rollouts import run_policy

    with pytest.raises(ValueError, match="episodes must be >= 1, got 0"):
        run_policy("RLLG/SafeCartpole-v0", "random", 0, 0)


def test_rllg_rollouts_follows_a_named_guide_and_names_a_misspelt_one(capsys):
    from rllg_envs.baselines.cli import main
    from rllg_envs.rollouts import run_policy

    task = "RLLG/PointReach-v0"
    assert main(["rollouts", "--env", task, "--guide", "navigator", "--episodes", "1"]) == 0
    row = next(line for line in capsys.readouterr().out.splitlines() if "| guide (`navigator`) |" in line)
    assert f"| {run_policy(task, 'guide', 1, 0, guide='navigator').mean:.1f} ± 0.0 | 0 | 1.00 |" in row
    with pytest.raises(SystemExit) as stop:
        main(["rollouts", "--env", task, "--guide", "navigater"])
    assert stop.value.code == 2
    assert "has no guide 'navigater'; did you mean 'navigator'?" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # every task must have it: Ball-in-Cup has no navigator
        main(["rollouts", "--env", "RLLG/BallInCup-v0", "--env", task, "--guide", "navigator"])
    assert "RLLG/BallInCup-v0 has no guide 'navigator'" in capsys.readouterr().err


TASK_IDS = ("RLLG/BallInCup-v0", "RLLG/PointCircle-v0", "RLLG/PointFall-v0", "RLLG/PointMass-v0",
            "RLLG/PointReach-v0", "RLLG/SafeCartpole-v0", "Toy/Dodge-v0")


@pytest.mark.parametrize("name, candidates, expected", [
    ("PointMass-v0", TASK_IDS, "RLLG/PointMass-v0"), ("rllg/pointmass-v0", TASK_IDS, "RLLG/PointMass-v0"),
    ("RLLG/SafeCartPole-v1", TASK_IDS, "RLLG/SafeCartpole-v0"), ("RLLG/PointCirlce-v0", TASK_IDS, "RLLG/PointCircle-v0"),
    ("Toy/Dodg-v0", TASK_IDS, "Toy/Dodge-v0"),
    # "RLLG/" and "-v0" are not a likeness: nothing is close to these.
    ("RLLG/Nope-v0", TASK_IDS, None), ("RLLG/Foo-v0", TASK_IDS, None),
    ("--seed", ("--epochs", "--seeds", "--schedule-period"), "--seeds"),
    ("--schedule-peroid", ("--epochs", "--seeds", "--schedule-period"), "--schedule-period"),
    ("--phi", ("--epochs", "--seeds", "--schedule-period"), None),
    ("gudie", ("guide", "render_mode"), "guide"), ("ball_in_cpu", ("ball_in_cup", "point_mass"), "ball_in_cup"),
])
def test_did_you_mean_looks_past_the_text_all_names_share(name, candidates, expected):
    from rllg_envs._errors import closest

    assert closest(name, candidates) == expected


def test_observation_noise_takes_numpy_seeds_and_one_row_like_many():
    from rllg_envs.guide import observation_noise

    rows = np.random.default_rng(0).normal(size=(4, 3)).astype(np.float32)
    for seed in (0, np.uint64(5), np.int64(5), np.uint64(2**64 - 1)):
        batch = observation_noise(rows, 2, seed)
        assert [observation_noise(r[None], 2, seed).tolist()[0] for r in rows] == batch.tolist(), seed
