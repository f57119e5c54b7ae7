"""The NPG pieces against independent computations."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax.flatten_util import ravel_pytree

from synergy_suite.agents.npg import learning, networks
from synergy_suite.agents.npg.config import NPGConfig



def test_fisher_vector_product_equals_dense_fisher():
    policy = networks.GaussianPolicy(action_dim=2, hidden=(5,), last_layer_scale=1.0)
    key_init, key_obs, key_v = jax.random.split(jax.random.PRNGKey(0), 3)
    obs = jax.random.normal(key_obs, (16, 3))
    params = policy.init(key_init, obs)
    params = jax.tree_util.tree_map(lambda x: x + 0.1, params)  # log_std != 0
    flat, unravel = ravel_pytree(params)
    old_mean, old_log_std = policy.apply(params, obs)
    dense = jax.hessian(lambda f: learning.mean_kl(policy, old_mean, old_log_std,
                                                   unravel(f), obs))(flat)
    damping = 1e-4
    fvp = learning.fisher_vector_product(policy, params, obs, damping)
    for v in jax.random.normal(key_v, (3, flat.size)):
        np.testing.assert_allclose(fvp(v), dense @ v + damping * v, rtol=1e-4, atol=1e-6)
    # And the Fisher is positive semi-definite, as a KL Hessian must be.
    assert np.linalg.eigvalsh(np.asarray(dense)).min() > -1e-5


def test_conjugate_gradient_solves_a_random_spd_system():
    rng = np.random.default_rng(0)
    m = rng.normal(size=(20, 20))
    a = jnp.asarray(m @ m.T + 20 * np.eye(20), jnp.float32)
    b = jnp.asarray(rng.normal(size=20), jnp.float32)
    x = learning.conjugate_gradient(lambda v: a @ v, b, iterations=30, tolerance=1e-12)
    np.testing.assert_allclose(a @ x, b, atol=1e-3)
    # With 10 iterations (mjrl's cap) it is already close on a well-conditioned system.
    x10 = learning.conjugate_gradient(lambda v: a @ v, b, iterations=10, tolerance=1e-12)
    assert np.linalg.norm(a @ x10 - b) < 0.05 * np.linalg.norm(b)


def test_gae_matches_a_hand_computed_case():
    rewards = np.array([1.0, 0.0, 2.0])
    values = np.array([0.5, 1.0, -1.0])
    gamma, lam = 0.9, 0.8
    # Truncated after the third step with V(s_3) = 3.
    d0 = 1.0 + 0.9 * 1.0 - 0.5
    d1 = 0.0 + 0.9 * -1.0 - 1.0
    d2 = 2.0 + 0.9 * 3.0 - (-1.0)
    expected = [d0 + 0.72 * d1 + 0.72 ** 2 * d2, d1 + 0.72 * d2, d2]
    advantages, returns = learning.gae(rewards, values, 3.0, gamma, lam)
    np.testing.assert_allclose(advantages, expected)
    np.testing.assert_allclose(returns, [1 + 0.9 * 0 + 0.81 * 2 + 0.729 * 3,
                                         0 + 0.9 * 2 + 0.81 * 3, 2 + 0.9 * 3])
    # After a true termination the bootstrap is 0.
    advantages, returns = learning.gae(rewards, values, 0.0, gamma, lam)
    assert advantages[2] == pytest.approx(2.0 + 1.0)
    assert returns[2] == pytest.approx(2.0)


def test_npg_step_has_the_requested_kl_and_improves_the_surrogate():
    config = NPGConfig(step_size=0.01)
    policy = networks.GaussianPolicy(action_dim=2, hidden=(8, 8))
    key = jax.random.PRNGKey(1)
    obs = jax.random.normal(key, (256, 4))
    params = policy.init(key, obs)
    actions = jax.random.normal(jax.random.PRNGKey(2), (256, 2))
    advantages = obs[:, 0] * actions[:, 0]  # rewards pushing the mean along obs[0]
    new_params, metrics = learning.npg_update(policy, config, params, obs, actions, advantages)
    # Eq. 8 puts the step on the KL = delta / 2 ellipse of the quadratic model.
    assert float(metrics["kl"]) == pytest.approx(config.step_size / 2, rel=0.2)
    assert float(metrics["surrogate_after"]) > float(metrics["surrogate_before"])


@pytest.mark.parametrize("init_log_std,min_log_std", [(0.0, -0.5), (-3.5, -4.0)])
def test_log_std_floor(init_log_std, min_log_std):
    config = NPGConfig(step_size=50.0, init_log_std=init_log_std, min_log_std=min_log_std)
    policy = networks.GaussianPolicy(action_dim=1, hidden=(4,), init_log_std=init_log_std)
    obs = jnp.ones((32, 2))
    params = policy.init(jax.random.PRNGKey(0), obs)
    actions = jnp.zeros((32, 1))  # actions at the mean: shrinking the std pays
    new_params, _ = learning.npg_update(policy, config, params, obs, actions,
                                        jnp.ones(32))
    assert float(new_params["params"]["log_std"][0]) == pytest.approx(min_log_std)


def test_an_initial_log_std_below_the_floor_is_refused():
    with pytest.raises(ValueError, match="init_log_std -3.5 lies below the floor min_log_std -3"):
        NPGConfig(init_log_std=-3.5)
    assert NPGConfig(init_log_std=-3.5, min_log_std=-4.0).min_log_std == -4.0


def test_policy_initialization_as_mjrl():
    policy = networks.GaussianPolicy(action_dim=30)
    params = policy.init(jax.random.PRNGKey(0), jnp.zeros((1, 10)))["params"]
    assert set(params) == {"hidden_0", "hidden_1", "mean", "log_std"}
    assert params["hidden_0"]["kernel"].shape == (10, 64)
    assert params["hidden_1"]["kernel"].shape == (64, 64)
    np.testing.assert_array_equal(params["log_std"], 0.0)
    assert float(jnp.abs(params["mean"]["kernel"]).max()) < 0.01  # scaled by 1e-2


def test_a_non_finite_step_is_rejected_and_the_policy_kept():
    from synergy_suite.agents import core

    learner = learning.NPGLearner(obs_dim=3, action_dim=2, horizon=5, config=NPGConfig(),
                                  seed=0)
    before = [np.asarray(x) for x in jax.tree_util.tree_leaves(learner.policy_params)]
    rng = np.random.default_rng(0)
    episodes = [core.Episode(observations=rng.normal(size=(6, 3)),
                             actions=np.full((5, 2), np.inf), rewards=rng.normal(size=5),
                             terminated=False, success=False, seed=i) for i in range(4)]
    metrics = learner.step(episodes)
    assert metrics["step_rejected"] == 1.0
    after = [np.asarray(x) for x in jax.tree_util.tree_leaves(learner.policy_params)]
    for a, b in zip(before, after):
        np.testing.assert_array_equal(a, b)
