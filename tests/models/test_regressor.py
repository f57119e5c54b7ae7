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


def test_reference_errors_see_a_pose_the_clouds_carry():
    # Each cloud is a blob whose place along x sets the pose: the nearest clouds know
    # the pose, the mean pose does not.
    rng = np.random.default_rng(0)
    n, joints = 120, 22
    s = rng.uniform(0, 1, n)
    clouds = rng.normal(scale=0.02, size=(n, 256, 3))
    clouds[..., 0] += s[:, None]
    clouds[:, 0] = [-0.1, -0.1, -0.1]  # a fixed point each, so every grid spans the same box
    clouds[:, 1] = [1.1, 0.1, 0.1]
    labels = np.outer(s, np.linspace(0.2, 1.5, joints))
    is_test = np.arange(n) % 5 == 0
    ranges = np.array([[0.0, 1.6]] * joints)
    errors = regressor.reference_errors(clouds, labels, is_test, ranges)
    assert set(errors) == {"mean_pose", "nearest_clouds"}
    mean_pose, nearest = np.array(errors["mean_pose"]), np.array(errors["nearest_clouds"])
    assert mean_pose.shape == nearest.shape == (joints,)
    assert np.all(nearest < 0.25 * mean_pose)
    np.testing.assert_allclose(  # the mean pose's error, by hand, for the last joint
        mean_pose[-1], np.mean(np.abs(labels[~is_test, -1].mean() - labels[is_test, -1]))
        / 1.6 * 100)
    assert regressor.reference_errors(clouds, labels, is_test, ranges) == errors  # seeded


def test_reference_errors_refuse_an_empty_split_and_take_fewer_neighbours():
    clouds, labels = np.zeros((6, 8, 3)), np.zeros((6, 22))
    ranges = np.array([[0.0, 1.0]] * 22)
    with pytest.raises(ValueError, match="at least one training"):
        regressor.reference_errors(clouds, labels, np.ones(6, bool), ranges)
    few = regressor.reference_errors(clouds, labels, np.arange(6) == 0, ranges)  # 5 < 9
    assert len(few["nearest_clouds"]) == 22
    with pytest.raises(ValueError, match="need clouds"):
        regressor.reference_errors(np.zeros((6, 8)), labels, np.arange(6) == 0, ranges)
