"""Policy and value networks (Flax, for the learner).

Actors run the 64x64 policy once per control step: a NumPy forward pass costs a
few microseconds, a jitted JAX call per step tens (dispatch), so actors never
import JAX; they get plain arrays from `policy_snapshot` (see acting.NumpyPolicy).
"""

from typing import Any, Dict, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np


class GaussianPolicy(nn.Module):
    """Tanh MLP mean and a state-independent log-std vector."""
    action_dim: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = 0.0
    last_layer_scale: float = 1e-2

    @nn.compact
    def __call__(self, observation):
        x = observation
        for i, width in enumerate(self.hidden):
            x = jnp.tanh(nn.Dense(width, name=f"hidden_{i}")(x))
        scale = self.last_layer_scale
        mean = nn.Dense(
            self.action_dim, name="mean",
            kernel_init=lambda *a: nn.initializers.lecun_normal()(*a) * scale)(x)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std),
                             (self.action_dim,))
        return mean, log_std


class ValueNetwork(nn.Module):
    """ReLU MLP on [normalized observation, time features] -> scalar."""
    hidden: Sequence[int] = (128, 128)

    @nn.compact
    def __call__(self, inputs):
        x = inputs
        for i, width in enumerate(self.hidden):
            x = nn.relu(nn.Dense(width, name=f"hidden_{i}")(x))
        return nn.Dense(1, name="out")(x)[..., 0]


def gaussian_log_prob(mean, log_std, action):
    return -0.5 * jnp.sum(((action - mean) / jnp.exp(log_std)) ** 2 + 2 * log_std
                          + jnp.log(2 * jnp.pi), axis=-1)


def time_features(step, horizon):
    """mjrl's value-input time features: t/T and its square and cube."""
    t = step / horizon
    return jnp.stack([t, t ** 2, t ** 3], axis=-1)


def policy_snapshot(params, obs_mean, obs_std, clip) -> Dict[str, Any]:
    """Plain NumPy copy of everything an actor needs to act."""
    p = jax.device_get(params)["params"]
    layers = sorted((k for k in p if k.startswith("hidden_")), key=lambda k: int(k[7:]))
    return {
        "weights": [(np.asarray(p[k]["kernel"]), np.asarray(p[k]["bias"])) for k in layers]
        + [(np.asarray(p["mean"]["kernel"]), np.asarray(p["mean"]["bias"]))],
        "log_std": np.asarray(p["log_std"]),
        "obs_mean": np.asarray(obs_mean, np.float64),
        "obs_std": np.asarray(obs_std, np.float64),
        "clip": float(clip),
    }
