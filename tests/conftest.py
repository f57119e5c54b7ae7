"""Shared fixtures: one compiled environment per task and test module."""

import os
import shutil
import tempfile

import numpy as np
import pytest

from synergy_suite import tasks


def pytest_configure(config):
    # One JAX compilation cache for the session, shared by pytest-xdist's workers and
    # every train.py they start: the same learner compiled again loads from it
    # (train.py twice: 22 s, then 12 s). Set here, before the workers spawn, and
    # removed at the end; a cache the caller set is left alone.
    if "JAX_COMPILATION_CACHE_DIR" not in os.environ and not hasattr(config, "workerinput"):
        config.jax_cache_dir = tempfile.mkdtemp(prefix="synergy-suite-tests-jax-")
        os.environ["JAX_COMPILATION_CACHE_DIR"] = config.jax_cache_dir
        os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
    config.addinivalue_line(
        "markers", "slow: a test of minutes (JAX compilation); the README's test command "
        "leaves it out, `pytest -n 2 -m slow tests` runs it")
    config.addinivalue_line(
        "markers", "heavy: a default test of about 15 s or more; collected first, so that "
        "pytest-xdist's workers do not end waiting on one of them")


def pytest_unconfigure(config):
    if getattr(config, "jax_cache_dir", None):
        shutil.rmtree(config.jax_cache_dir, ignore_errors=True)


def pytest_collection_modifyitems(session, config, items):
    # A stable sort: heavy tests first, each group in its usual order.
    items.sort(key=lambda item: item.get_closest_marker("heavy") is None)


@pytest.fixture(scope="module", params=tasks.ALL)
def task_env(request):
    """(name, env) for every registered task; reset freely, but do not mutate config."""
    env = tasks.load(request.param, seed=0)
    env.reset()
    yield request.param, env
    env.close()


def hold_action(env):
    """The normalized action that holds the hand at its home pose.

    (The zero action commands every actuator's mid-range, which moves the hand.)
    """
    task = env.task
    return task.action_space.from_control(task.hand.home_control(env.physics))


def place_object(env, position, quaternion=(1.0, 0.0, 0.0, 0.0)):
    """Teleport the object (at rest) and recompute kinematics."""
    physics = env.physics
    env.task.prop.set_pose(physics, position=np.asarray(position), quaternion=quaternion)
    env.task.prop.set_velocity(physics, velocity=np.zeros(3), angular_velocity=np.zeros(3))
    physics.forward()


def eq10(physics, task):
    """The paper's Eq. 10 recomputed from named physics quantities."""
    palm = physics.named.data.site_xpos["adroit/S_grasp"]
    target = physics.named.data.site_xpos["target"]
    obj = task.prop.get_pose(physics)[0]
    r_po = np.linalg.norm(palm - obj)
    r_pt = np.linalg.norm(palm - target)
    r_ot = np.linalg.norm(obj - target)
    return -r_po + (1 - r_pt - r_ot) * float(obj[2] > task.lift_threshold)
