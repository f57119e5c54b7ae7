"""Synergy model training: CNF (both objectives) reduces its loss and resumes exactly;
the regressor fits; the build writes Table 1 rows and a loadable bundle."""

import dataclasses

import jax
import numpy as np
import pytest

from synergy_suite.models import cnf, regressor, training


def _toy_clouds(n=6, points=128, seed=0):
    """Points on small rings of different radii: a family a latent can tell apart."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, (n, points))
    radius = np.linspace(0.5, 1.5, n)[:, None]
    return np.stack([radius * np.cos(angle), radius * np.sin(angle),
                     0.05 * rng.normal(size=(n, points))], axis=-1).astype(np.float32)


SMALL = training.CNFTrainConfig(iterations=40, batch_clouds=4, encoder_points=64,
                                field_points=64, learning_rate=3e-3, warmup=5,
                                checkpoint_every=10)


@pytest.mark.heavy
def test_flow_matching_training_reduces_the_loss_and_refuses_foreign_checkpoints(tmp_path):
    """One training run (its step compiles once): the loss falls; its checkpoint is
    refused by another configuration, and a broken one is refused and left as is."""
    path = tmp_path / "ckpt.msgpack"
    _, history = training.train_cnf(_toy_clouds(), SMALL, checkpoint_path=str(path),
                                    progress=False)
    assert np.mean(history["loss"][-10:]) < 0.8 * np.mean(history["loss"][:5])
    with pytest.raises(training.CheckpointError, match="another configuration"):
        training.train_cnf(_toy_clouds(), dataclasses.replace(SMALL, z_dim=16),
                           checkpoint_path=str(path), progress=False)
    path.write_bytes(b"garbage")
    with pytest.raises(training.CheckpointError, match="not a readable"):
        training.train_cnf(_toy_clouds(), SMALL, checkpoint_path=str(path), progress=False)
    assert path.read_bytes() == b"garbage"


@pytest.mark.slow  # a minute of compiling the ODE solve's gradient
def test_likelihood_training_runs_and_improves():
    config = dataclasses.replace(SMALL, objective="likelihood", iterations=8, field_points=32,
                                 train_solver=cnf.SolverConfig(rtol=1e-2, atol=1e-2))
    _, history = training.train_cnf(_toy_clouds(), config, progress=False)
    assert np.all(np.isfinite(history["loss"]))
    assert np.mean(history["loss"][-3:]) < np.mean(history["loss"][:3])


@pytest.mark.slow  # a minute; the NPG and residual resume tests stay in the default run
def test_resumed_training_equals_uninterrupted(tmp_path):
    config = dataclasses.replace(SMALL, iterations=6, checkpoint_every=3)
    whole, _ = training.train_cnf(_toy_clouds(), config, progress=False)
    path = str(tmp_path / "ckpt.msgpack")
    training.train_cnf(_toy_clouds(), config, checkpoint_path=path, progress=False,
                       stop_after=4)  # a crash after iteration 4: checkpoint at 3
    resumed, history = training.train_cnf(_toy_clouds(), config, checkpoint_path=path,
                                          progress=False)
    assert len(history["loss"]) == 6
    for a, b in zip(jax.tree_util.tree_leaves(whole["params"]),
                    jax.tree_util.tree_leaves(resumed["params"])):
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-5, atol=1e-6)


def test_regressor_fits_a_small_synthetic_mapping():
    rng = np.random.default_rng(0)
    z = rng.uniform(-1, 1, (256, 4)).astype(np.float32)
    targets = np.tanh(z @ rng.normal(size=(4, 22))).astype(np.float32)
    variables, losses = training.train_regressor(
        z, targets, training.RegressorTrainConfig(iterations=400, batch_size=64,
                                                  learning_rate=1e-3), progress=False)
    assert losses[-1] < 0.1 * losses[0]
    predicted = training.predict(variables, z)
    assert np.mean((predicted - targets) ** 2) < 0.05
    assert regressor.hidden_of(variables) == training.RegressorTrainConfig().hidden


def test_bad_training_inputs_are_rejected():
    with pytest.raises(ValueError, match="objective"):
        training.CNFTrainConfig(objective="gan")
    with pytest.raises(ValueError, match="shape"):
        training.train_cnf(np.zeros((4, 10, 2)), SMALL, progress=False)
    with pytest.raises(ValueError, match="latents"):
        training.train_regressor(np.zeros((4, 4)), np.zeros((5, 22)),
                                 training.RegressorTrainConfig(iterations=1))
    with pytest.raises(ValueError, match="hidden widths must be positive"):
        training.RegressorTrainConfig(hidden=(64, 0))
