"""The CNF on small synthetic data, with a small field (real widths are a config)."""

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from scipy import stats

from synergy_suite.models import cnf, metrics

FAST = cnf.SolverConfig(rtol=1e-4, atol=1e-4)


def _field_and_params(hidden=(32, 32), z_dim=2, seed=0):
    field = cnf.VectorField(hidden)
    params = field.init(jax.random.PRNGKey(seed), jnp.zeros((4, 3)), 0.0, jnp.zeros(z_dim))
    return field, params


def test_default_field_is_three_512_concat_squash_layers():
    field = cnf.VectorField()
    params = field.init(jax.random.PRNGKey(0), jnp.zeros((2, 3)), 0.0, jnp.zeros(4))["params"]
    widths = [params[f"ConcatSquash_{i}"]["linear"]["kernel"].shape for i in range(4)]
    assert widths == [(3, 512), (512, 512), (512, 512), (512, 3)]
    assert params["ConcatSquash_0"]["gate"]["kernel"].shape == (5, 512)  # ctx = [t, z]


def test_zero_field_likelihood_is_the_standard_normal():
    field, params = _field_and_params()
    params = jax.tree_util.tree_map(jnp.zeros_like, params)  # f = 0: the identity flow
    points = jax.random.normal(jax.random.PRNGKey(1), (50, 3))
    logp = cnf.log_likelihood(field, params, jnp.zeros(2), points, config=FAST)
    expected = stats.multivariate_normal(np.zeros(3), np.eye(3)).logpdf(np.asarray(points))
    np.testing.assert_allclose(logp, expected, rtol=1e-5)


@pytest.mark.slow  # the likelihood objective (not the default): 40 s of compiling
def test_likelihood_of_samples_is_consistent_with_the_change_of_variables():
    """For a random field, exact and Hutchinson traces agree on average, and a
    sample's log-density equals log N(noise) minus the forward trace integral."""
    field, params = _field_and_params(seed=3)
    z = jnp.array([0.5, -1.0])
    noise = jax.random.normal(jax.random.PRNGKey(2), (200, 3))
    points = cnf.sample(field, params, z, noise, FAST)
    exact = cnf.log_likelihood(field, params, z, points, config=FAST)
    # Going back from the samples recovers the noise's density up to the flow's volume
    # change; check against the Jacobian determinant of the sampling map.
    sample_one = lambda n: cnf.sample(field, params, z, n[None], FAST)[0]
    jacobians = jnp.stack([jax.jacrev(sample_one)(n) for n in noise[:3]])
    log_det = jnp.linalg.slogdet(jacobians)[1]
    log_noise = -0.5 * jnp.sum(noise[:3] ** 2, -1) - 1.5 * jnp.log(2 * jnp.pi)
    np.testing.assert_allclose(exact[:3], log_noise - log_det, atol=1e-3)
    hutchinson = cnf.log_likelihood(field, params, z, points, key=jax.random.PRNGKey(4),
                                    config=cnf.SolverConfig(rtol=1e-4, atol=1e-4,
                                                            trace="hutchinson"))
    assert abs(float(jnp.mean(hutchinson - exact))) < 0.1


def test_bad_trace_option():
    field, params = _field_and_params()
    with pytest.raises(ValueError, match="exact' or 'hutchinson'"):
        cnf.log_likelihood(field, params, jnp.zeros(2), jnp.zeros((2, 3)),
                           config=cnf.SolverConfig(trace="stochastic"))
    with pytest.raises(ValueError, match="needs a PRNG key"):
        cnf.log_likelihood(field, params, jnp.zeros(2), jnp.zeros((2, 3)),
                           config=cnf.SolverConfig(trace="hutchinson"))


def _ring(n, radius, rng):
    angle = rng.uniform(0, 2 * np.pi, n)
    return np.stack([radius * np.cos(angle), radius * np.sin(angle),
                     0.05 * rng.normal(size=n)], axis=1)


@pytest.mark.parametrize("objective", [
    "flow_matching", pytest.param("likelihood", marks=pytest.mark.slow)])  # a minute
def test_both_objectives_learn_a_conditional_shape(objective):
    """Two latents, two rings of different radius: reconstructions match their ring."""
    rng = np.random.default_rng(0)
    field, params = _field_and_params(hidden=(64, 64))
    codes = jnp.array([[1.0, 0.0], [0.0, 1.0]])
    clouds = jnp.asarray(np.stack([_ring(256, 0.5, rng), _ring(256, 1.5, rng)]), jnp.float32)
    optimizer = optax.adam(3e-3)
    opt_state = optimizer.init(params)
    solver = cnf.SolverConfig(rtol=1e-3, atol=1e-3)

    def loss(p, key):
        keys = jax.random.split(key, 2)
        if objective == "flow_matching":
            per = [cnf.flow_matching_loss(field, p, codes[i], clouds[i], keys[i])
                   for i in range(2)]
        else:
            per = [cnf.likelihood_loss(field, p, codes[i], clouds[i, :64], keys[i], solver)
                   for i in range(2)]
        return sum(per) / 2

    @jax.jit
    def step(p, s, key):
        value, grads = jax.value_and_grad(loss)(p, key)
        updates, s = optimizer.update(grads, s, p)
        return optax.apply_updates(p, updates), s, value

    key = jax.random.PRNGKey(0)
    iterations = 300 if objective == "flow_matching" else 150
    for i in range(iterations):
        key, sub = jax.random.split(key)
        params, opt_state, value = step(params, opt_state, sub)
    noise = jax.random.normal(jax.random.PRNGKey(9), (256, 3))
    for i, radius in enumerate((0.5, 1.5)):
        recon = np.asarray(cnf.sample(field, params, codes[i], noise, solver))
        radii = np.linalg.norm(recon[:, :2], axis=1)
        assert abs(np.median(radii) - radius) < 0.35, (objective, i, np.median(radii))
    small = np.asarray(cnf.sample(field, params, codes[0], noise, solver))
    large = np.asarray(cnf.sample(field, params, codes[1], noise, solver))
    assert (metrics.chamfer_distance(small, np.asarray(clouds[0]))
            < metrics.chamfer_distance(small, np.asarray(clouds[1])))
    assert (metrics.chamfer_distance(large, np.asarray(clouds[1]))
            < metrics.chamfer_distance(large, np.asarray(clouds[0])))
