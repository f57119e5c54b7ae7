"""The NPG learner: GAE, the natural gradient step (Eq. 7-9) and the value fit.

Pure JAX functions, jitted once per batch shape (a run's batches all have one
shape: episodes x horizon). The Fisher matrix is never formed: Fisher-vector
products are Hessian-vector products of the mean KL (jax.jvp over jax.grad).
"""

import dataclasses
import functools
import time
from typing import Any, Dict, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax
from absl import logging
from jax.flatten_util import ravel_pytree
from scipy import signal

from synergy_suite.agents import core
from synergy_suite.agents.npg import networks
from synergy_suite.agents.npg.config import NPGConfig

STATE_VERSION = 1


# ---- advantages ---------------------------------------------------------------------
def discounted_cumsum(x: np.ndarray, factor: float) -> np.ndarray:
    """y[t] = x[t] + factor * y[t + 1], by a linear filter (no Python loop)."""
    return signal.lfilter([1.0], [1.0, -factor], x[::-1])[::-1]


def gae(rewards, values, bootstrap, discount, gae_lambda):
    """Advantages and value targets of one episode.

    values: V(s_0..s_{T-1}); bootstrap: V(s_T) after a time-limit truncation,
    0 after a true termination.
    """
    next_values = np.append(values[1:], bootstrap)
    deltas = rewards + discount * next_values - values
    advantages = discounted_cumsum(deltas, discount * gae_lambda)
    returns = discounted_cumsum(
        np.append(rewards, bootstrap), discount)[:-1]  # bootstrapped discounted returns
    return advantages, returns


# ---- natural gradient -----------------------------------------------------------------
def conjugate_gradient(matvec, b, iterations, tolerance):
    """Solves A x = b for SPD A given x -> A x, from x = 0 (fixed iteration cap)."""
    def cond(state):
        i, _, _, _, rdotr = state
        return (i < iterations) & (rdotr > tolerance)

    def body(state):
        i, x, r, p, rdotr = state
        z = matvec(p)
        alpha = rdotr / (p @ z)
        x, r = x + alpha * p, r - alpha * z
        new_rdotr = r @ r
        p = r + (new_rdotr / rdotr) * p
        return i + 1, x, r, p, new_rdotr

    x0 = jnp.zeros_like(b)
    _, x, _, _, _ = jax.lax.while_loop(cond, body, (0, x0, b, b, b @ b))
    return x


def mean_kl(policy, old_mean, old_log_std, params, observations):
    """Mean analytic KL(old || new) between diagonal Gaussians."""
    mean, log_std = policy.apply(params, observations)
    var_old, var_new = jnp.exp(2 * old_log_std), jnp.exp(2 * log_std)
    kl = (log_std - old_log_std + (var_old + (old_mean - mean) ** 2) / (2 * var_new) - 0.5)
    return jnp.mean(jnp.sum(kl, axis=-1))


def fisher_vector_product(policy, params, observations, damping):
    """v -> (F + damping I) v on flat vectors, with F the Hessian of the mean KL."""
    old_mean, old_log_std = jax.lax.stop_gradient(policy.apply(params, observations))
    flat, unravel = ravel_pytree(params)
    kl_grad = jax.grad(lambda p: mean_kl(policy, old_mean, old_log_std, p, observations))

    def product(v):
        _, hvp = jax.jvp(kl_grad, (params,), (unravel(v),))
        return ravel_pytree(hvp)[0] + damping * v
    return product


def npg_update(policy, config: NPGConfig, params, observations, actions, advantages,
               demo_observations=None, demo_actions=None, demo_weight=0.0):
    """One natural gradient step of normalized size (Eq. 8).

    With demonstrations (DAPG's augmented gradient), each demonstrated
    (observation, action) joins the surrogate with the advantage `demo_weight`;
    the Fisher matrix stays that of the policy's own samples, as in mjrl.
    """
    old_mean, old_log_std = jax.lax.stop_gradient(policy.apply(params, observations))
    old_logp = networks.gaussian_log_prob(old_mean, old_log_std, actions)
    with_demos = demo_observations is not None
    if with_demos:
        demo_old_logp = jax.lax.stop_gradient(
            networks.gaussian_log_prob(*policy.apply(params, demo_observations), demo_actions))
    count = advantages.shape[0] + (demo_observations.shape[0] if with_demos else 0)

    def surrogate(p):
        mean, log_std = policy.apply(p, observations)
        ratio = jnp.exp(networks.gaussian_log_prob(mean, log_std, actions) - old_logp)
        total = jnp.sum(ratio * advantages)
        if with_demos:
            demo_logp = networks.gaussian_log_prob(
                *policy.apply(p, demo_observations), demo_actions)
            total = total + demo_weight * jnp.sum(jnp.exp(demo_logp - demo_old_logp))
        return total / count

    flat, unravel = ravel_pytree(params)
    gradient = ravel_pytree(jax.grad(surrogate)(params))[0]  # Eq. 7
    fvp = fisher_vector_product(policy, params, observations, config.cg_damping)
    direction = conjugate_gradient(fvp, gradient, config.cg_iterations, config.cg_tolerance)
    alpha = jnp.sqrt(config.step_size / (gradient @ direction + 1e-20))
    new_params = unravel(flat + alpha * direction)
    # The log-std floor (mjrl projects the parameter after each step).
    inner = dict(new_params["params"])
    inner["log_std"] = jnp.maximum(inner["log_std"], config.min_log_std)
    new_params = {**new_params, "params": inner}
    metrics = {
        "alpha": alpha,
        "surrogate_before": surrogate(params),
        "surrogate_after": surrogate(new_params),
        "kl": mean_kl(policy, old_mean, old_log_std, new_params, observations),
        "gradient_norm": jnp.linalg.norm(gradient),
    }
    return new_params, metrics


# ---- regression by minibatch Adam ------------------------------------------------------
def minibatch_adam(loss, optimizer, epochs: int, batch_size: int, params, opt_state, inputs,
                   targets, key):
    """`epochs` shuffled passes of minibatch Adam on loss(params, x, y).

    Returns the parameters, the optimizer state and the (epochs, batches) losses.
    """
    n = inputs.shape[0]
    batch = min(batch_size, n)
    num_batches = n // batch

    def minibatch(carry, indices):
        p, s = carry
        value, grads = jax.value_and_grad(loss)(p, inputs[indices], targets[indices])
        updates, s = optimizer.update(grads, s, p)
        return (optax.apply_updates(p, updates), s), value

    def epoch(carry, epoch_key):
        order = jax.random.permutation(epoch_key, n)[: num_batches * batch]
        return jax.lax.scan(minibatch, carry, order.reshape(num_batches, batch))

    (params, opt_state), losses = jax.lax.scan(epoch, (params, opt_state),
                                               jax.random.split(key, epochs))
    return params, opt_state, losses


def fit_value(value_net, optimizer, config: NPGConfig, params, opt_state, inputs, targets,
              key):
    """`value_epochs` passes of minibatch Adam on (inputs, targets)."""
    def loss(p, x, y):
        return jnp.mean((value_net.apply(p, x) - y) ** 2)

    params, opt_state, losses = minibatch_adam(loss, optimizer, config.value_epochs,
                                               config.value_batch_size, params, opt_state,
                                               inputs, targets, key)
    return params, opt_state, jnp.mean(losses[-1])


def behaviour_cloning(policy, optimizer, epochs: int, batch_size: int, params, opt_state,
                      observations, actions, key):
    """Minibatch Adam on the mean-squared error of the policy mean (DAPG's BC stage).

    The log-std gets no gradient from this loss and keeps its initial value.
    """
    def loss(p, x, y):
        return jnp.mean((policy.apply(p, x)[0] - y) ** 2)

    params, _, losses = minibatch_adam(loss, optimizer, epochs, batch_size, params,
                                       opt_state, observations, actions, key)
    return params, loss(params, observations, actions), losses[0, 0]


# ---- observation normalization ------------------------------------------------------
@dataclasses.dataclass
class RunningNormalizer:
    """Running mean and variance of observations (parallel Welford updates)."""
    mean: np.ndarray
    var: np.ndarray
    count: float = 1e-4

    @classmethod
    def create(cls, dim):
        return cls(np.zeros(dim), np.ones(dim))

    def update(self, batch: np.ndarray):
        batch_mean, batch_var, n = batch.mean(0), batch.var(0), batch.shape[0]
        delta, total = batch_mean - self.mean, self.count + n
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + batch_var * n
                    + delta ** 2 * self.count * n / total) / total
        self.count = total

    @property
    def std(self):
        return np.sqrt(self.var + 1e-8)


class NPGLearner(core.Learner):
    """Policy (NPG), value baseline (Adam) and the observation normalizer."""

    def __init__(self, obs_dim: int, action_dim: int, horizon: int, config: NPGConfig,
                 seed: int):
        self._config, self._horizon = config, horizon
        self._policy = networks.GaussianPolicy(
            action_dim, tuple(config.policy_hidden), config.init_log_std,
            config.last_layer_scale)
        self._value = networks.ValueNetwork(tuple(config.value_hidden))
        self._optimizer = optax.adam(config.value_learning_rate)
        key_policy, key_value, self._key = jax.random.split(jax.random.PRNGKey(seed), 3)
        self._policy_params = self._policy.init(key_policy, jnp.zeros((1, obs_dim)))
        self._value_params = self._value.init(key_value, jnp.zeros((1, obs_dim + 3)))
        self._opt_state = self._optimizer.init(self._value_params)
        self._normalizer = RunningNormalizer.create(obs_dim)
        self._obs_dim, self._action_dim = obs_dim, action_dim
        self._steps = 0
        self._npg_update = jax.jit(functools.partial(npg_update, self._policy, config))
        self._fit_value = jax.jit(functools.partial(
            fit_value, self._value, self._optimizer, config))
        self._predict_value = jax.jit(self._value.apply)
        self._demo_observations = self._demo_actions = None
        self._normalizer_frozen = False  # set by warm_start

    @property
    def policy(self):
        return self._policy

    @property
    def policy_params(self):
        return self._policy_params

    def _normalize(self, observations):
        clip = self._config.observation_clip
        return np.clip((observations - self._normalizer.mean) / self._normalizer.std,
                       -clip, clip)

    def _value_inputs(self, normalized, lengths):
        steps = np.concatenate([np.arange(n) for n in lengths])
        return np.concatenate([normalized, np.asarray(
            networks.time_features(steps.astype(np.float64), self._horizon))], axis=1)

    def warm_start(self, observations: np.ndarray, actions: np.ndarray) -> Dict[str, float]:
        """Behaviour cloning on demonstrations, before the first NPG step.

        The normalizer first takes these observations' statistics (replacing any
        earlier ones), so the cloned policy sees the inputs it will act on; the
        policy continues from its current parameters.
        """
        if self._steps:
            raise RuntimeError("warm_start must come before the first NPG step")
        config = self._config
        self._normalizer = RunningNormalizer.create(self._obs_dim)
        self._normalizer.update(observations)
        self._normalizer_frozen = True
        optimizer = optax.adam(config.bc_learning_rate)
        fit = jax.jit(functools.partial(behaviour_cloning, self._policy, optimizer,
                                        config.bc_epochs, config.bc_batch_size))
        self._key, bc_key = jax.random.split(self._key)
        self._policy_params, final_mse, first_mse = fit(
            self._policy_params, optimizer.init(self._policy_params),
            jnp.asarray(self._normalize(observations)), jnp.asarray(actions), bc_key)
        return {"bc_first_batch_mse": float(first_mse), "bc_final_mse": float(final_mse)}

    def set_demonstrations(self, observations: np.ndarray, actions: np.ndarray):
        """Demonstrations for the augmented gradient (weight lambda0 * lambda1^step)."""
        if observations.shape[1:] != (self._obs_dim,) or actions.shape[1:] != (
                self._action_dim,) or len(observations) != len(actions):
            raise ValueError(f"demonstrations of shapes {observations.shape} and "
                             f"{actions.shape} do not fit (N, {self._obs_dim}) and "
                             f"(N, {self._action_dim})")
        self._demo_observations = np.asarray(observations, np.float64)
        self._demo_actions = np.asarray(actions, np.float64)

    def _demo_arguments(self):
        """(observations, actions, weight) for npg_update, or () without demonstrations."""
        config = self._config
        weight = config.demo_lambda0 * config.demo_lambda1 ** self._steps
        if self._demo_observations is None or weight < config.demo_min_weight:
            return (), 0.0
        return (jnp.asarray(self._normalize(self._demo_observations)),
                jnp.asarray(self._demo_actions), weight), weight

    def step(self, episodes: Sequence[core.Episode]) -> Dict[str, float]:
        config = self._config
        start = time.perf_counter()
        # Values of every state including each episode's last, in one call.
        all_obs = np.concatenate([e.observations for e in episodes])
        lengths_plus_one = [e.length + 1 for e in episodes]
        values = np.asarray(self._predict_value(
            self._value_params, self._value_inputs(self._normalize(all_obs),
                                                   lengths_plus_one)))
        advantages, returns, offset = [], [], 0
        for episode in episodes:
            v = values[offset:offset + episode.length + 1]
            offset += episode.length + 1
            adv, ret = gae(episode.rewards, v[:-1], 0.0 if episode.terminated else v[-1],
                           config.discount, config.gae_lambda)
            advantages.append(adv)
            returns.append(ret)
        advantages, returns = np.concatenate(advantages), np.concatenate(returns)
        whitened = (advantages - advantages.mean()) / (advantages.std() + 1e-6)

        observations = np.concatenate([e.observations[:-1] for e in episodes])
        actions = np.concatenate([e.actions for e in episodes])
        normalized = self._normalize(observations)
        demo_arguments, demo_weight = self._demo_arguments()
        new_params, metrics = self._npg_update(
            self._policy_params, jnp.asarray(normalized), jnp.asarray(actions),
            jnp.asarray(whitened), *demo_arguments)
        finite = all(bool(jnp.isfinite(x).all()) for x in jax.tree_util.tree_leaves(new_params))
        if finite:
            self._policy_params = new_params
        else:  # a degenerate solve: keep the policy rather than hand actors NaNs
            logging.warning("NPG step %d gave non-finite parameters; step rejected",
                            self._steps)
        jax.block_until_ready(self._policy_params)
        update_time = time.perf_counter() - start

        # The baseline is fitted after the policy update (mjrl's order).
        self._key, fit_key = jax.random.split(self._key)
        inputs = self._value_inputs(normalized, [e.length for e in episodes])
        self._value_params, self._opt_state, value_loss = self._fit_value(
            self._value_params, self._opt_state, jnp.asarray(inputs), jnp.asarray(returns),
            fit_key)
        jax.block_until_ready(self._value_params)
        value_time = time.perf_counter() - start - update_time
        # Updated last, so a batch is always judged with the normalizer it was
        # sampled with. A cloned policy keeps the statistics it was cloned with: moved,
        # they change its function (measured: a clone at 45 % success fell to 0 % in
        # five NPG steps of KL 0.005 while its inputs drifted).
        if not self._normalizer_frozen:
            self._normalizer.update(observations)
        self._steps += 1
        out = {k: float(v) for k, v in metrics.items()}
        out.update(value_loss=float(value_loss), mean_log_std=float(
            np.mean(self._policy_params["params"]["log_std"])),
            time_policy_update=update_time, time_value_fit=value_time,
            step_rejected=float(not finite), demo_weight=float(demo_weight))
        return out

    def zero_mean_output(self):
        """Sets the policy's last layer to zero, so its mean action is 0 everywhere: a
        residual policy becomes its plan alone. The log-std and the rest stay."""
        def zero(path, leaf):
            return jnp.zeros_like(leaf) if any(
                getattr(key, "key", None) == "mean" for key in path) else leaf
        self._policy_params = jax.tree_util.tree_map_with_path(zero, self._policy_params)

    def get_variables(self, names):
        variables = {"policy": networks.policy_snapshot(
            self._policy_params, self._normalizer.mean, self._normalizer.std,
            self._config.observation_clip)}
        return [variables[name] for name in names]

    def save(self) -> Dict[str, Any]:
        to_numpy = lambda tree: jax.tree_util.tree_map(np.asarray, jax.device_get(tree))
        return {
            "version": STATE_VERSION,
            "shapes": (self._obs_dim, self._action_dim, self._horizon),
            "policy_params": to_numpy(self._policy_params),
            "value_params": to_numpy(self._value_params),
            # Leaves only: optax's state classes in the pickle would make every reader
            # of a checkpoint (eval.py, actors) import JAX; restore() re-threads them.
            "opt_state": [np.asarray(x) for x in
                          jax.tree_util.tree_leaves(jax.device_get(self._opt_state))],
            "normalizer": (self._normalizer.mean.copy(), self._normalizer.var.copy(),
                           self._normalizer.count),
            "normalizer_frozen": self._normalizer_frozen,
            "key": np.asarray(self._key),  # a legacy uint32 PRNGKey
            "steps": self._steps,
        }

    def restore(self, state: Dict[str, Any]):
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"learner state version {state.get('version')!r}; this "
                             f"release reads version {STATE_VERSION}")
        shapes = (self._obs_dim, self._action_dim, self._horizon)
        if tuple(state["shapes"]) != shapes:
            raise ValueError(f"learner state is for (obs, action, horizon) = "
                             f"{tuple(state['shapes'])}, this task has {shapes}")
        like = lambda ref, new: jax.tree_util.tree_map(
            lambda r, n: jnp.asarray(n, dtype=r.dtype), ref, new)
        self._policy_params = like(self._policy_params, state["policy_params"])
        self._value_params = like(self._value_params, state["value_params"])
        self._opt_state = jax.tree_util.tree_unflatten(
            jax.tree_util.tree_structure(self._opt_state),
            [jnp.asarray(x) for x in jax.tree_util.tree_leaves(state["opt_state"])])
        mean, var, count = state["normalizer"]
        self._normalizer = RunningNormalizer(np.array(mean), np.array(var), float(count))
        self._normalizer_frozen = bool(state.get("normalizer_frozen", False))
        self._key = jnp.asarray(state["key"], dtype=jnp.uint32)
        self._steps = int(state["steps"])
