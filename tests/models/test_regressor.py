import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from synergy_suite.models import regressor
from synergy_suite.tasks import adroit


def test_learns_a_smooth_map_from_z_to_joint_angles():
    rng = np.random.default_rng(0)
    ranges = np.array([[0.0, 1.6]] * 22)
    z = rng.uniform(-1, 1, size=(512, 4))
    mix = rng.normal(size=(4, 22))
    angles = 0.8 + 0.6 * np.tanh(z @ mix / 2)
    model = regressor.JointRegressor()
    variables = model.init(jax.random.PRNGKey(0), jnp.zeros((2, 4)))
    params, stats = variables["params"], variables["batch_stats"]
    optimizer = optax.adam(3e-3)
    opt_state = optimizer.init(params)
    x, y = jnp.asarray(z, jnp.float32), jnp.asarray(angles, jnp.float32)

    @jax.jit
    def step(params, stats, opt_state):
        def loss(p):
            pred, updates = model.apply({"params": p, "batch_stats": stats}, x, train=True,
                                        mutable=["batch_stats"])
            return jnp.mean((pred - y) ** 2), updates["batch_stats"]
        (value, stats), grads = jax.value_and_grad(loss, has_aux=True)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), stats, opt_state, value

    for _ in range(300):
        params, stats, opt_state, value = step(params, stats, opt_state)
    predicted = model.apply({"params": params, "batch_stats": stats}, x)
    errors = regressor.per_joint_error_percent(predicted, angles, ranges)
    assert errors.shape == (22,) and errors.max() < 5.0  # the paper's bar: < 5 % per joint


def test_per_joint_error_percent():
    ranges = [[0.0, 2.0], [-1.0, 1.0]]
    errors = regressor.per_joint_error_percent([[1.0, 0.5]], [[0.8, 0.0]], ranges)
    np.testing.assert_allclose(errors, [10.0, 25.0])
    with pytest.raises(ValueError, match="shapes differ"):
        regressor.per_joint_error_percent(np.zeros((2, 3)), np.zeros((2, 3)), ranges)
    assert len(adroit.FINGER_JOINTS) == regressor.NUM_FINGER_JOINTS
