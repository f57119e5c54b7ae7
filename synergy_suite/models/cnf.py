"""Conditional continuous normalizing flow on 3-D points (the paper's Eq. 1-4).

The vector field f(x, t, z) is an MLP of concat-squash layers (PointFlow):
h' = Linear(h) * sigmoid(G(ctx)) + B(ctx), ctx = [t, z], tanh in between.
Points flow from a standard Gaussian at t = 0 to the contact cloud at t = 1:
- `sample` integrates dx/dt = f forward (reconstruction, conditioned on z);
- `log_likelihood` integrates backward with the log-density change,
  log p(x1 | z) = log N(x0; 0, I) - integral_0^1 trace(df/dx) dt, the trace
  exact (three Jacobian-vector products for 3-D points) or Hutchinson's;
- two training objectives for the same field: maximum likelihood through the
  solve (the paper's; gradients by diffrax's checkpointed back-propagation) and
  conditional flow matching (regress f(x_t, t, z) onto x1 - x0 along the straight
  path x_t = (1 - t) x0 + t x1; no solve while training).
PointFlow learns its time horizon (T = 0.5 at init); here it is fixed at 1,
the flow-matching convention, so both objectives share one field.
"""

from typing import Sequence

import diffrax
import flax.linen as nn
import jax
import jax.numpy as jnp

from synergy_suite.models.train_configs import SolverConfig  # noqa: F401  re-exported


class ConcatSquash(nn.Module):
    features: int

    @nn.compact
    def __call__(self, x, context):
        gate = jax.nn.sigmoid(nn.Dense(self.features, name="gate")(context))
        bias = nn.Dense(self.features, use_bias=False, name="hyper_bias")(context)
        return nn.Dense(self.features, name="linear")(x) * gate + bias


class VectorField(nn.Module):
    """f(x, t, z): points (..., 3), scalar t, latent z broadcast over the points."""
    hidden: Sequence[int] = (512, 512, 512)

    @nn.compact
    def __call__(self, x, t, z):
        t = jnp.broadcast_to(jnp.asarray(t, x.dtype), x.shape[:-1] + (1,))
        z = jnp.broadcast_to(z, x.shape[:-1] + z.shape[-1:])
        context = jnp.concatenate([t, z], axis=-1)
        h = x
        for width in self.hidden:
            h = jnp.tanh(ConcatSquash(width)(h, context))
        return ConcatSquash(3)(h, context)


def _solve(term, y0, t0, t1, config: SolverConfig):
    solution = diffrax.diffeqsolve(
        term, diffrax.Tsit5(), t0=t0, t1=t1, dt0=None, y0=y0,
        stepsize_controller=diffrax.PIDController(rtol=config.rtol, atol=config.atol,
                                                  dtmin=1e-4),
        max_steps=config.max_steps, adjoint=diffrax.RecursiveCheckpointAdjoint())
    return jax.tree_util.tree_map(lambda leaf: leaf[-1], solution.ys), solution.stats


def sample(field: VectorField, params, z, noise, config: SolverConfig = SolverConfig()):
    """Reconstruction: Gaussian `noise` (N, 3) carried to t = 1 under latent z."""
    term = diffrax.ODETerm(lambda t, x, args: field.apply(params, x, t, z))
    points, _ = _solve(term, noise, 0.0, 1.0, config)
    return points


def _trace_exact(fn, x):
    """Per-point trace of the 3x3 Jacobian: 3 JVPs over all points at once."""
    basis = jnp.eye(3, dtype=x.dtype)
    diagonal = [jax.jvp(fn, (x,), (jnp.broadcast_to(e, x.shape),))[1][..., i]
                for i, e in enumerate(basis)]
    return sum(diagonal)


def log_likelihood(field: VectorField, params, z, points, key=None,
                   config: SolverConfig = SolverConfig()):
    """log p(points | z) per point (Eq. 2-4), by the backward augmented solve."""
    if config.trace == "hutchinson":
        if key is None:
            raise ValueError("the Hutchinson trace needs a PRNG key")
        epsilon = jax.random.normal(key, points.shape, points.dtype)  # fixed per solve
    elif config.trace != "exact":
        raise ValueError(f"trace must be 'exact' or 'hutchinson', got {config.trace!r}")

    def dynamics(t, state, args):
        x, _ = state
        fn = lambda y: field.apply(params, y, t, z)
        if config.trace == "exact":
            velocity = fn(x)
            trace = _trace_exact(fn, x)
        else:
            velocity, jvp = jax.jvp(fn, (x,), (epsilon,))
            trace = jnp.sum(jvp * epsilon, axis=-1)
        return velocity, trace

    state0 = (points, jnp.zeros(points.shape[:-1], points.dtype))
    (x0, delta), _ = _solve(diffrax.ODETerm(dynamics), state0, 1.0, 0.0, config)
    log_normal = -0.5 * jnp.sum(x0 ** 2, axis=-1) - 1.5 * jnp.log(2 * jnp.pi)
    return log_normal + delta


def flow_matching_loss(field: VectorField, params, z, points, key):
    """Conditional flow matching on the straight Gaussian-to-data path."""
    key_noise, key_t = jax.random.split(key)
    x0 = jax.random.normal(key_noise, points.shape, points.dtype)
    t = jax.random.uniform(key_t, points.shape[:-1] + (1,), points.dtype)
    xt = (1 - t) * x0 + t * points
    predicted = field.apply(params, xt, t, z)
    return jnp.mean(jnp.sum((predicted - (points - x0)) ** 2, axis=-1))


def likelihood_loss(field: VectorField, params, z, points, key,
                    config: SolverConfig = SolverConfig()):
    """The paper's objective: mean negative log-likelihood per point."""
    return -jnp.mean(log_likelihood(field, params, z, points, key, config))
