import jax
import jax.numpy as jnp
import numpy as np
import pytest

from synergy_suite.models.pointnet import PointNetEncoder


@pytest.fixture(scope="module")
def encoder_and_variables():
    encoder = PointNetEncoder(z_dim=4)
    points = jax.random.normal(jax.random.PRNGKey(0), (2, 64, 3))
    return encoder, encoder.init(jax.random.PRNGKey(1), points, train=False)


def test_shapes_and_order_invariance(encoder_and_variables):
    encoder, variables = encoder_and_variables
    points = jax.random.normal(jax.random.PRNGKey(2), (3, 128, 3))
    z, penalty = encoder.apply(variables, points)
    assert z.shape == (3, 4) and penalty.shape == ()
    permuted = points[:, jax.random.permutation(jax.random.PRNGKey(3), 128)]
    np.testing.assert_allclose(encoder.apply(variables, permuted)[0], z, rtol=1e-5, atol=1e-6)
    # And it is not constant: different clouds give different codes.
    other = encoder.apply(variables, points * 2.0 + 1.0)[0]
    assert np.abs(np.asarray(other - z)).max() > 1e-3


def test_layer_widths_as_the_paper():
    encoder = PointNetEncoder(z_dim=16)
    variables = encoder.init(jax.random.PRNGKey(0), jnp.zeros((1, 8, 3)))
    params = variables["params"]
    kernels = [params[f"Dense_{i}"]["kernel"].shape for i in range(7)]
    assert kernels == [(3, 128), (128, 128), (128, 256), (256, 512), (512, 256), (256, 64),
                       (64, 16)]
    assert params["input_tnet"]["Dense_5"]["kernel"].shape == (64, 9)
    assert params["feature_tnet"]["Dense_5"]["kernel"].shape == (64, 128 * 128)


def test_trains_to_separate_two_shapes():
    """A few Adam steps on two synthetic shapes push their codes apart along z."""
    import optax
    rng = np.random.default_rng(0)
    sphere = rng.normal(size=(8, 64, 3))
    sphere /= np.linalg.norm(sphere, axis=-1, keepdims=True)
    line = np.zeros((8, 64, 3))
    line[..., 0] = rng.uniform(-1, 1, size=(8, 64))
    points = jnp.asarray(np.concatenate([sphere, line]), jnp.float32)
    labels = jnp.asarray([1.0] * 8 + [-1.0] * 8)
    encoder = PointNetEncoder(z_dim=4)
    variables = encoder.init(jax.random.PRNGKey(0), points, train=False)
    params, stats = variables["params"], variables["batch_stats"]
    optimizer = optax.adam(1e-3)
    opt_state = optimizer.init(params)

    def loss(params, stats):
        (z, penalty), updates = encoder.apply({"params": params, "batch_stats": stats}, points,
                                              train=True, mutable=["batch_stats"])
        return jnp.mean((z[:, 0] - labels) ** 2) + 1e-3 * penalty, updates["batch_stats"]

    @jax.jit
    def step(params, stats, opt_state):
        (value, stats), grads = jax.value_and_grad(loss, has_aux=True)(params, stats)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return optax.apply_updates(params, updates), stats, opt_state, value

    first = None
    for _ in range(40):
        params, stats, opt_state, value = step(params, stats, opt_state)
        first = value if first is None else first
    assert float(value) < 0.3 * float(first)
    z, _ = encoder.apply({"params": params, "batch_stats": stats}, points)
    assert float(jnp.mean(z[:8, 0])) > float(jnp.mean(z[8:, 0]))
