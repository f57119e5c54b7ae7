"""Training loops of the synergy models: encoder + CNF decoder, then the regressor.

`train_cnf` fits the PointNet encoder and the CNF vector field together on
contact clouds, with either objective of `cnf` (the paper's likelihood through
the solve, or flow matching), Adam under a warmup-cosine schedule, and an
atomic checkpoint every `checkpoint_every` iterations that a rerun resumes
from (bit for bit: the PRNG key is part of the state). `train_regressor` fits
R(z) on frozen encoder codes. One jitted step function each, built once.
"""

import os
import time
from typing import Callable, Optional

import jax
import jax.numpy as jnp
import numpy as np
import optax
import tqdm
from flax import serialization

from synergy_suite import fileio
from synergy_suite.models import cnf, metrics, pointnet, regressor
from synergy_suite.models.train_configs import (  # noqa: F401  re-exported
    OBJECTIVES, CNFTrainConfig, RegressorTrainConfig)

def _subsample(key, clouds, count):
    """`count` random points (with replacement) of each cloud in (B, N, 3)."""
    index = jax.random.randint(key, clouds.shape[:1] + (count,), 0, clouds.shape[1])
    return jnp.take_along_axis(clouds, index[..., None], axis=1)


def init_cnf_state(config: CNFTrainConfig):
    key = jax.random.PRNGKey(config.seed)
    k_enc, k_field, key = jax.random.split(key, 3)
    encoder = pointnet.PointNetEncoder(config.z_dim).init(
        k_enc, jnp.zeros((2, 16, 3)), train=False)
    field = cnf.VectorField().init(k_field, jnp.zeros((16, 3)), 0.0, jnp.zeros(config.z_dim))
    params = dict(encoder=encoder["params"], field=field)
    optimizer = _cnf_optimizer(config)
    return dict(params=params, batch_stats=encoder["batch_stats"],
                opt_state=optimizer.init(params), step=jnp.int32(0), key=key)


def _cnf_optimizer(config):
    schedule = optax.warmup_cosine_decay_schedule(
        0.0, config.learning_rate, min(config.warmup, config.iterations),
        max(config.iterations, config.warmup + 1), end_value=0.1 * config.learning_rate)
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))


def make_cnf_step(config: CNFTrainConfig) -> Callable:
    """The jitted (state, clouds (B, N, 3)) -> (state, metrics) training step."""
    encoder, field = pointnet.PointNetEncoder(config.z_dim), cnf.VectorField()
    optimizer = _cnf_optimizer(config)

    def loss_fn(params, batch_stats, clouds, key):
        k_enc, k_pts, k_obj = jax.random.split(key, 3)
        (z, penalty), updates = encoder.apply(
            dict(params=params["encoder"], batch_stats=batch_stats),
            _subsample(k_enc, clouds, config.encoder_points), train=True,
            mutable=["batch_stats"])
        points = _subsample(k_pts, clouds, config.field_points)
        keys = jax.random.split(k_obj, clouds.shape[0])
        if config.objective == "flow_matching":
            per_cloud = jax.vmap(lambda zi, pi, ki: cnf.flow_matching_loss(
                field, params["field"], zi, pi, ki))(z, points, keys)
        else:
            per_cloud = jax.vmap(lambda zi, pi, ki: cnf.likelihood_loss(
                field, params["field"], zi, pi, ki, config.train_solver))(z, points, keys)
        objective = jnp.mean(per_cloud)
        return objective + config.penalty_weight * penalty, (objective, updates["batch_stats"])

    @jax.jit
    def step(state, clouds):
        key, sub = jax.random.split(state["key"])
        (_, (objective, batch_stats)), grads = jax.value_and_grad(loss_fn, has_aux=True)(
            state["params"], state["batch_stats"], clouds, sub)
        updates, opt_state = optimizer.update(grads, state["opt_state"], state["params"])
        params = optax.apply_updates(state["params"], updates)
        new = dict(params=params, batch_stats=batch_stats, opt_state=opt_state,
                   step=state["step"] + 1, key=key)
        return new, dict(loss=objective, grad_norm=optax.tree.norm(grads))

    return step


def encoder_variables(state):
    return dict(params=state["params"]["encoder"], batch_stats=state["batch_stats"])


class CheckpointError(RuntimeError):
    """A CNF checkpoint that cannot be used; it is left untouched."""


def _save_checkpoint(path, state, history, config):
    payload = dict(state=serialization.to_state_dict(state),
                   history={k: np.asarray(v, np.float64) for k, v in history.items()},
                   config=repr(config))
    fileio.atomic_write(path, serialization.msgpack_serialize(payload))


def _load_checkpoint(path, template_state, config):
    try:
        with open(path, "rb") as f:
            payload = serialization.msgpack_restore(f.read())
        state = serialization.from_state_dict(template_state, payload["state"])
    except Exception as e:
        raise CheckpointError(f"{path}: not a readable CNF checkpoint ({e}); move it away "
                              "to start over") from e
    if payload.get("config") != repr(config):
        raise CheckpointError(f"{path}: written by another configuration "
                              f"({payload.get('config')}); use another workdir")
    history = {k: np.asarray(v).tolist() for k, v in payload["history"].items()}
    return state, history


def train_cnf(train_clouds: np.ndarray, config: CNFTrainConfig,
              checkpoint_path: Optional[str] = None,
              on_iteration: Optional[Callable[[int, dict], None]] = None,
              progress: bool = True, description: str = "cnf",
              stop_after: Optional[int] = None):
    """Trains (or resumes) encoder + field on normalized (n, N, 3) clouds.

    `on_iteration(i, state)` runs after iterations i (1-based) for evaluations.
    `stop_after` stops after that many iterations of this call, as a crash would.
    Returns (state, history) with the per-iteration objective and wall time.
    """
    clouds = np.asarray(train_clouds, np.float32)
    if clouds.ndim != 3 or clouds.shape[2] != 3 or len(clouds) == 0:
        raise ValueError(f"train clouds must have shape (n, N, 3), got {clouds.shape}")
    state = init_cnf_state(config)
    history = dict(loss=[], seconds=[])
    if checkpoint_path and os.path.exists(checkpoint_path):
        state, history = _load_checkpoint(checkpoint_path, state, config)
    step = make_cnf_step(config)
    rng = np.random.default_rng(config.seed)
    start_step = int(state["step"])
    for _ in range(start_step):  # replay the batch order so a resume matches a full run
        rng.integers(len(clouds), size=config.batch_clouds)
    bar = tqdm.trange(start_step, config.iterations, desc=description, disable=not progress,
                      initial=start_step, total=config.iterations)
    elapsed = history["seconds"][-1] if history["seconds"] else 0.0
    for i in bar:
        t0 = time.perf_counter()
        batch = clouds[rng.integers(len(clouds), size=config.batch_clouds)]
        state, stats = step(state, batch)
        loss = float(stats["loss"])
        if not np.isfinite(loss):
            raise FloatingPointError(f"{description}: non-finite loss at iteration {i + 1}")
        elapsed += time.perf_counter() - t0
        history["loss"].append(loss)
        history["seconds"].append(elapsed)
        bar.set_postfix(loss=f"{loss:.4f}")
        if on_iteration is not None:
            on_iteration(i + 1, state)
        if checkpoint_path and ((i + 1) % config.checkpoint_every == 0
                                or i + 1 == config.iterations):
            _save_checkpoint(checkpoint_path, state, history, config)
        if stop_after is not None and i + 1 - start_step >= stop_after:
            break
    bar.close()
    return state, history


def encode(encoder_vars, clouds, z_dim: int, batch: int = 32) -> np.ndarray:
    """Latents of normalized clouds (n, N, 3) with the encoder in evaluation mode."""
    apply = _encoder_apply(z_dim)
    out = [np.asarray(apply(encoder_vars, jnp.asarray(clouds[i:i + batch], jnp.float32)))
           for i in range(0, len(clouds), batch)]
    return np.concatenate(out).reshape(-1, z_dim)


def _encoder_apply(z_dim):
    model = pointnet.PointNetEncoder(z_dim)
    return jax.jit(lambda variables, x: model.apply(variables, x)[0])


def reconstruction_errors(state, test_clouds, z_dim: int, num_points: int, seed: int = 0,
                          solver: cnf.SolverConfig = cnf.SolverConfig(rtol=1e-4, atol=1e-4)):
    """Mean Chamfer and exact EMD between test clouds and their reconstructions
    (both with `num_points` points, normalized units), and the reconstructions."""
    z = encode(encoder_variables(state), test_clouds, z_dim)
    field = cnf.VectorField()
    decode = jax.jit(lambda zi, noise: cnf.sample(field, state["params"]["field"], zi, noise,
                                                  solver))
    rng = np.random.default_rng(seed)
    chamfer, emd, recon = [], [], []
    for zi, cloud in zip(z, test_clouds):
        noise = rng.standard_normal((num_points, 3)).astype(np.float32)
        points = np.asarray(decode(jnp.asarray(zi), jnp.asarray(noise)))
        target = cloud[rng.choice(len(cloud), num_points, replace=False)]
        chamfer.append(metrics.chamfer_distance(target, points))
        emd.append(metrics.earth_movers_distance(target, points))
        recon.append(points)
    return float(np.mean(chamfer)), float(np.mean(emd)), np.array(recon)


def train_regressor(z: np.ndarray, targets: np.ndarray, config: RegressorTrainConfig,
                    progress: bool = True, description: str = "regressor"):
    """Fits R(z) -> targets (normalized joint angles) by MSE; returns (variables, losses)."""
    z, targets = np.asarray(z, np.float32), np.asarray(targets, np.float32)
    if len(z) != len(targets) or z.ndim != 2 or targets.ndim != 2:
        raise ValueError(f"need (n, z_dim) latents and (n, joints) targets, got {z.shape} "
                         f"and {targets.shape}")
    model = regressor.JointRegressor(hidden=tuple(config.hidden), num_joints=targets.shape[1])
    variables = model.init(jax.random.PRNGKey(config.seed), jnp.zeros((2, z.shape[1])))
    optimizer = optax.adam(config.learning_rate)
    opt_state = optimizer.init(variables["params"])

    @jax.jit
    def step(params, batch_stats, opt_state, zb, ub):
        def loss_fn(p):
            out, updates = model.apply(dict(params=p, batch_stats=batch_stats), zb, train=True,
                                       mutable=["batch_stats"])
            return jnp.mean((out - ub) ** 2), updates["batch_stats"]
        (loss, batch_stats), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        updates, opt_state = optimizer.update(grads, opt_state)
        return optax.apply_updates(params, updates), batch_stats, opt_state, loss

    params, batch_stats = variables["params"], variables["batch_stats"]
    rng = np.random.default_rng(config.seed)
    losses = []
    for _ in tqdm.trange(config.iterations, desc=description, disable=not progress):
        pick = rng.integers(len(z), size=min(config.batch_size, len(z)))
        params, batch_stats, opt_state, loss = step(params, batch_stats, opt_state,
                                                    z[pick], targets[pick])
        losses.append(float(loss))
    return dict(params=params, batch_stats=batch_stats), losses


def predict(variables, z, num_joints: int = regressor.NUM_FINGER_JOINTS) -> np.ndarray:
    model = regressor.JointRegressor(hidden=regressor.hidden_of(variables), num_joints=num_joints)
    return np.asarray(model.apply(variables, jnp.asarray(z, jnp.float32)))
