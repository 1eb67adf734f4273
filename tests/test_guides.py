"""The guide interface: batching, input checks, composition, the tasks' guides."""

import gymnasium as gym
import numpy as np
import pytest

import rllg_envs
from rllg_envs import CompositeGuide, FunctionGuide, Guide, make_guide

from conftest import ALL_TASKS


def _sampled_observations(task, n=300, seed=0):
    """Observations visited under random actions, over a few episodes."""
    env = gym.make(task)
    rng = np.random.default_rng(seed)
    obs_list = []
    for ep in range(3):
        obs, _ = env.reset(seed=seed + ep)
        for _ in range(n // 3):
            obs_list.append(obs)
            obs, _, term, trunc, _ = env.step(rng.uniform(-1, 1, env.action_space.shape).astype(np.float32))
            if term or trunc:
                obs, _ = env.reset()
    env.close()
    return np.stack(obs_list), env.action_space


@pytest.mark.parametrize("task", ALL_TASKS)
def test_batched_equals_looped_and_actions_in_space(task):
    guide = make_guide(task)
    obs, space = _sampled_observations(task)
    actions, lam = guide.action(obs), guide.confidence(obs)
    assert actions.shape == (len(obs),) + space.shape and actions.dtype == np.float32
    assert lam.shape == (len(obs),) and lam.dtype == np.float32
    assert np.all((lam >= 0) & (lam <= 1))
    assert np.all(actions >= -1) and np.all(actions <= 1)
    looped_a = np.stack([guide.action(o) for o in obs])
    looped_l = np.array([guide.confidence(o) for o in obs])
    np.testing.assert_array_equal(actions, looped_a)
    np.testing.assert_array_equal(lam, looped_l)
    a2, l2 = guide(obs)
    np.testing.assert_array_equal(a2, actions)
    np.testing.assert_array_equal(l2, lam)


@pytest.mark.parametrize("task", ALL_TASKS)
def test_env_info_matches_the_guide(task):
    env = gym.make(task)
    guide = make_guide(task)
    confidence = rllg_envs.task_spec(task).confidence
    obs, info = env.reset(seed=1)
    for _ in range(50):
        assert info["lambda"] == float(confidence(obs[None])[0])
        np.testing.assert_array_equal(info["guide_action"], guide.action(obs))
        assert info["lambda"] == guide.confidence(obs)
        obs, _, term, trunc, info = env.step(env.action_space.sample())
        if term or trunc:
            break
    env.close()


def test_make_guide_from_env_instance_and_wrapped_env():
    env = gym.make("RLLG/SafeCartpole-v0")
    assert make_guide(env).name == make_guide(env.unwrapped).name == "safe_cartpole_guide"


def test_safe_cartpole_guide_values():
    guide = make_guide("RLLG/SafeCartpole-v0")
    obs = np.zeros((5, 5), dtype=np.float32)
    obs[:, 0] = [-1.0, -0.2, 0.0, 0.19, 0.5]
    np.testing.assert_array_equal(guide.confidence(obs), [1, 1, 0, 0, 1])
    np.testing.assert_array_equal(guide.action(obs)[:, 0], [1, 1, 0, -1, -1])


def test_ball_in_cup_lambda_uses_cup_x():
    lam = rllg_envs.task_spec("RLLG/BallInCup-v0").confidence
    # cup_x, cup_z, ball_x, ball_z, velocities
    rows = np.array(
        [
            [0.0, 0.0, 0.0, 0.10, 0, 0, 0, 0],  # well below: 1
            [0.0, 0.0, 0.0, 0.32, 0, 0, 0, 0],  # in the band, under the mouth: 0
            [0.0, 0.0, 0.10, 0.32, 0, 0, 0, 0],  # in the band, beside the cup: 1
            [0.10, 0.0, 0.10, 0.32, 0, 0, 0, 0],  # cup moved under the ball: 0
            # The authors' bug compared ball_x with cup_z: here |0.1 - 0.3| > 0.05 would say 1.
            [0.10, 0.30, 0.10, 0.62, 0, 0, 0, 0],
            [0.0, 0.0, 0.0, 0.40, 0, 0, 0, 0],  # above: 0
        ],
        dtype=np.float32,
    )
    np.testing.assert_array_equal(lam(rows), [1, 0, 1, 0, 0, 0])


def test_point_mass_lambda_threshold():
    lam = rllg_envs.task_spec("RLLG/PointMass-v0").confidence
    rows = np.array([[0.2, 0, 0, 0], [0.08, 0.08, 0, 0], [0.09, 0.0, 0, 0]], dtype=np.float32)
    np.testing.assert_array_equal(lam(rows), [1, 1, 0])


def test_every_task_ships_its_default_guide():
    for task in ALL_TASKS:
        assert isinstance(make_guide(task), Guide)


def test_a_guide_factory_that_returns_no_guide_is_refused():
    entry = rllg_envs.GuideEntry("builtins:dict", "not a guide factory")
    with pytest.raises(TypeError, match="guide factory builtins:dict returned dict, not a Guide"):
        entry.build("RLLG/PointMass-v0")
    with pytest.raises(ImportError, match="RLLG/PointMass-v0: guide factory 'rllg_envs.guides.nope:x' cannot be loaded"):
        rllg_envs.GuideEntry("rllg_envs.guides.nope:x", "a typo").build("RLLG/PointMass-v0")


def test_unknown_guide_and_task_names():
    with pytest.raises(KeyError, match="no guide 'nope'"):
        make_guide("RLLG/SafeCartpole-v0", "nope")
    with pytest.raises(KeyError, match="unknown RLLG task"):
        make_guide("RLLG/Nope-v0")
    with pytest.raises(KeyError, match="no guide"):
        gym.make("RLLG/SafeCartpole-v0", guide="nope")
    with pytest.raises(TypeError):
        make_guide(42)


def test_wrong_observation_shapes_are_rejected():
    guide = make_guide("RLLG/SafeCartpole-v0")
    for bad in (np.zeros(4), np.zeros((3, 6)), np.zeros((2, 3, 5)), np.float32(0.0)):
        with pytest.raises(ValueError, match=r"expected an observation of shape \(5,\)"):
            guide.action(bad)
        with pytest.raises(ValueError, match="safe_cartpole_guide.confidence"):
            guide.confidence(bad)


def _left_action(obs):
    return np.full((len(obs), 1), -0.5, dtype=np.float32)


def _left_conf(obs):
    return (obs[:, 0] < 0).astype(np.float32) * 0.8


def test_composite_guide_picks_the_most_confident_part():
    cart = make_guide("RLLG/SafeCartpole-v0")
    left = FunctionGuide(_left_action, _left_conf, 5, 1, name="left")
    both = CompositeGuide([cart, left])
    obs = np.zeros((4, 5), dtype=np.float32)
    obs[:, 0] = [-1.0, -0.1, 0.1, 1.0]
    np.testing.assert_allclose(both.confidence(obs), [1.0, 0.8, 0.0, 1.0])
    np.testing.assert_array_equal(both.action(obs)[:, 0], [1.0, -0.5, -1.0, -1.0])
    assert isinstance(both, Guide)
    # Works anywhere a guide does, e.g. in the env.
    env = gym.make("RLLG/SafeCartpole-v0", guide=both)
    obs, info = env.reset(seed=0)
    assert info["lambda"] == both.confidence(obs)


def test_composite_guide_rejects_mismatched_parts():
    with pytest.raises(ValueError, match="dims"):
        CompositeGuide([make_guide("RLLG/SafeCartpole-v0"), FunctionGuide(_left_action, _left_conf, 4, 1)])
    with pytest.raises(ValueError):
        CompositeGuide([])


def test_env_rejects_a_guide_of_the_wrong_size():
    with pytest.raises(ValueError, match="expects obs_dim=4"):
        gym.make("RLLG/SafeCartpole-v0", guide=FunctionGuide(_left_action, _left_conf, 4, 1))
