"""Scripted demonstrations, behaviour cloning and DAPG's augmented gradient, for real."""

import os

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents import executors, point_mass
from synergy_suite.agents.npg import (acting, builder, demonstrations, learning, networks,
                                      training)
from synergy_suite.agents.npg.config import NPGConfig, TrainConfig


def _apple(space="joints", time_limit=30):
    return tasks.load("relocate_apple", time_limit=time_limit, action_space=space)


def test_collect_is_seeded_in_spec_and_round_trips(tmp_path):
    env = _apple("synergy_grip")
    first = demonstrations.collect(env, 2, seed=5, progress=False)
    again = demonstrations.collect(env, 2, seed=5, progress=False)
    obs_dim, action_dim = builder.environment_shapes(env)
    assert first.observations.shape == (60, obs_dim)
    assert first.actions.shape == (60, action_dim) and np.abs(first.actions).max() <= 1.0
    np.testing.assert_array_equal(first.actions, again.actions)
    other = demonstrations.collect(env, 2, seed=6, progress=False)
    assert not np.array_equal(first.observations, other.observations)

    path = str(tmp_path / demonstrations.FILE_NAME)
    demonstrations.save(path, first)
    back = demonstrations.load(path, obs_dim, action_dim)
    np.testing.assert_array_equal(back.observations, first.observations)
    np.testing.assert_array_equal(back.episode_returns, first.episode_returns)
    with pytest.raises(demonstrations.DemonstrationError, match=r"needs \(N, 7\)"):
        demonstrations.load(path, 7, action_dim)
    with open(path, "wb") as f:
        f.write(b"not an npz")
    with pytest.raises(demonstrations.DemonstrationError, match="not a readable"):
        demonstrations.load(path, obs_dim, action_dim)
    assert open(path, "rb").read() == b"not an npz"  # left in place


def test_collect_refuses_an_environment_without_a_relocate_task():
    with pytest.raises(TypeError, match="need a relocate task"):
        demonstrations.collect(point_mass.PointMassFactory(10)(), 1, seed=0, progress=False)


def test_behaviour_cloning_fits_a_synthetic_mapping():
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(2048, 6))
    actions = np.tanh(obs @ rng.normal(size=(6, 3)) * 0.5)
    learner = learning.NPGLearner(6, 3, 50, NPGConfig(bc_epochs=20, bc_batch_size=64), seed=0)
    log_std = np.asarray(learner.policy_params["params"]["log_std"]).copy()
    fit = learner.warm_start(obs, actions)
    assert fit["bc_final_mse"] < 0.02 < fit["bc_first_batch_mse"], fit
    snapshot = learner.get_variables(["policy"])[0]
    policy = acting.NumpyPolicy(snapshot)  # actors see the cloned policy, normalizer included
    assert np.mean((policy.mean(obs[0]) - actions[0]) ** 2) < 0.05
    np.testing.assert_array_equal(snapshot["log_std"], log_std)  # BC leaves it alone


def test_demonstrations_pull_the_natural_gradient_step_towards_them():
    config = NPGConfig()
    policy = networks.GaussianPolicy(2, (16,), 0.0, 1e-2)
    params = policy.init(jax.random.PRNGKey(0), jnp.zeros((1, 4)))
    rng = np.random.default_rng(1)
    obs = jnp.asarray(rng.normal(size=(256, 4)))
    actions = jnp.asarray(rng.normal(size=(256, 2)))
    advantages = jnp.asarray(rng.normal(size=256))
    demo_obs = jnp.asarray(rng.normal(size=(128, 4)))
    demo_actions = jnp.full((128, 2), 0.8)

    def demo_log_likelihood(p):
        return float(jnp.mean(networks.gaussian_log_prob(*policy.apply(p, demo_obs),
                                                         demo_actions)))

    plain, _ = learning.npg_update(policy, config, params, obs, actions, advantages)
    guided, metrics = learning.npg_update(policy, config, params, obs, actions, advantages,
                                          demo_obs, demo_actions, 10.0)
    assert demo_log_likelihood(guided) > demo_log_likelihood(plain) + 0.05
    assert 0 < float(metrics["kl"]) < 2 * config.step_size  # still a trust-region step


def test_warm_start_comes_before_the_first_step():
    learner = learning.NPGLearner(3, 2, 10, NPGConfig(), seed=0)
    obs = np.zeros((8, 3))
    learner._steps = 1  # as after one NPG step
    with pytest.raises(RuntimeError, match="before the first NPG step"):
        learner.warm_start(obs, np.zeros((8, 2)))
    with pytest.raises(ValueError, match="do not fit"):
        learner.set_demonstrations(obs, np.zeros((8, 5)))


def _demo_config(**kwargs):
    base = dict(task="relocate_apple", action_space="joints", seed=2, iterations=2,
                episodes_per_iteration=2, time_limit=30, executor="local", eval_every=2,
                eval_episodes=2, checkpoint_every=1, demo_episodes=2)
    base.update(kwargs)
    return TrainConfig(**base)


def _loop(config, workdir):
    factory = builder.make_env_factory(config)
    return training.TrainingLoop(config, str(workdir), factory,
                                 executors.LocalExecutor(factory), progress=False)


@pytest.mark.heavy
def test_a_run_with_demonstrations_clones_then_resumes_without_recollecting(tmp_path):
    loop = _loop(_demo_config(), tmp_path)
    history = loop.run()
    assert len(history) == 2 and history[0]["demo_weight"] == pytest.approx(1e-2)
    assert history[1]["demo_weight"] == pytest.approx(1e-2 * 0.95)
    demo_file = tmp_path / demonstrations.FILE_NAME
    assert (tmp_path / "demonstrations.json").exists()
    stamp = os.stat(demo_file).st_mtime_ns

    longer = _loop(_demo_config(iterations=3), tmp_path)  # resumes at 2: no new BC
    assert longer.iteration == 2
    assert longer.run()[-1]["demo_weight"] == pytest.approx(1e-2 * 0.95 ** 2)
    assert os.stat(demo_file).st_mtime_ns == stamp

    with pytest.raises(training.CheckpointError, match="different run"):
        _loop(_demo_config(demo_episodes=3), tmp_path)  # the config itself differs


def test_the_clone_is_scored_and_checkpointed_before_npg(tmp_path):
    config = _demo_config(observe_time=True, iterations=1, eval_every=1)
    loop = _loop(config, tmp_path)
    assert loop.iteration == 0 and (tmp_path / training.CHECKPOINT_NAME).exists()
    import json
    summary = json.loads((tmp_path / "demonstrations.json").read_text())
    assert summary["episodes"] == 2 and summary["steps"] == 2 * 30
    # The clone NPG starts from (the checkpointed policy) is evaluated as the final one.
    clone = training.load_checkpoint(str(tmp_path / training.CHECKPOINT_NAME))["policy"]
    factory = builder.make_env_factory(config)
    success, episode_return = training.evaluate_snapshot(executors.LocalExecutor(factory),
                                                         clone, config, 0)
    assert summary["clone_eval_success_rate"] == success
    assert summary["clone_eval_return"] == pytest.approx(episode_return, rel=1e-9)
    obs_dim, _ = builder.environment_shapes(builder.make_env_factory(config)())
    assert obs_dim == builder.environment_shapes(_apple())[0] + 1  # time_fraction
    loop.run()


def test_a_cloned_policy_keeps_its_normalizer_through_steps_and_resumes():
    from synergy_suite.agents import core
    rng = np.random.default_rng(0)
    obs, actions = rng.normal(size=(256, 3)), rng.uniform(-1, 1, size=(256, 2))
    fresh = learning.NPGLearner(3, 2, 5, NPGConfig(), seed=0)
    cloned = learning.NPGLearner(3, 2, 5, NPGConfig(bc_epochs=1), seed=0)
    cloned.warm_start(obs, actions)
    stats = cloned.get_variables(["policy"])[0]["obs_mean"].copy()
    episodes = [core.Episode(observations=rng.normal(5.0, 2.0, size=(6, 3)),
                             actions=rng.uniform(-1, 1, size=(5, 2)),
                             rewards=rng.normal(size=5), terminated=False, success=False,
                             seed=i) for i in range(4)]
    for learner in (fresh, cloned):
        learner.step(episodes)
    np.testing.assert_array_equal(cloned.get_variables(["policy"])[0]["obs_mean"], stats)
    assert fresh.get_variables(["policy"])[0]["obs_mean"].mean() > 1.0  # it does follow
    resumed = learning.NPGLearner(3, 2, 5, NPGConfig(bc_epochs=1), seed=0)
    resumed.restore(cloned.save())
    resumed.step(episodes)
    np.testing.assert_array_equal(resumed.get_variables(["policy"])[0]["obs_mean"], stats)
