"""Physics scenes: the options reach the compiled model, the control step never changes."""

import dataclasses

import numpy as np
import pytest

from synergy_suite import tasks
from synergy_suite.agents.npg import builder, config as config_lib, training
from synergy_suite.tasks import physics


@pytest.mark.parametrize("name", tasks.ALL)
@pytest.mark.parametrize("scene", list(physics.SCENES))
def test_scene_reaches_the_compiled_model_and_keeps_the_control_step(name, scene):
    env = tasks.load(name, seed=0, physics=scene)
    env.reset()
    options, opt = physics.get(scene), env.physics.model.opt
    assert opt.timestep == pytest.approx(options.timestep)
    assert (opt.iterations, opt.ls_iterations, opt.noslip_iterations) == (
        options.iterations, options.ls_iterations, options.noslip_iterations)
    assert opt.tolerance == pytest.approx(options.tolerance)
    assert env.task.physics_steps_per_control_step == options.substeps
    assert env.control_timestep() == pytest.approx(physics.CONTROL_TIMESTEP)
    timestep = env.step(np.zeros(env.action_spec().shape))
    assert env.physics.data.time == pytest.approx(physics.CONTROL_TIMESTEP)
    assert np.isfinite(timestep.reward)


def test_the_default_scene_is_the_fast_one_and_dapg_keeps_dapg_s_options():
    assert tasks.load("relocate_apple").task.config.physics == physics.DEFAULT_SCENE == "fast"
    dapg = physics.get("dapg")
    assert (dapg.substeps, dapg.iterations, dapg.noslip_iterations) == (5, 20, 20)
    assert dapg.timestep == pytest.approx(0.002)
    assert physics.get("fast").substeps < dapg.substeps


def test_unknown_scene_and_bad_options_are_refused():
    with pytest.raises(ValueError, match="unknown physics scene 'slow'; known: dapg, fast"):
        tasks.load("relocate_apple", physics="slow")
    with pytest.raises(ValueError, match="unknown physics scene"):
        config_lib.TrainConfig(task="relocate_apple", physics="slow")
    for bad in (dict(substeps=0), dict(iterations=1.5), dict(noslip_iterations=-1),
                dict(tolerance=0.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            physics.PhysicsOptions(**bad)


def test_same_seed_same_trajectory_in_both_scenes_and_the_scenes_differ():
    def rollout(scene):
        env = tasks.load("relocate_banana", seed=3, physics=scene)
        env.reset()
        rng = np.random.RandomState(0)
        return np.array([env.step(rng.uniform(-1, 1, 30)).observation["palm_to_object"]
                         for _ in range(30)])

    fast = rollout("fast")
    np.testing.assert_array_equal(fast, rollout("fast"))
    assert not np.array_equal(fast, rollout("dapg"))  # a different integration


def test_runs_carry_their_scene_and_old_runs_load_in_dapg_s():
    config = config_lib.TrainConfig(task="relocate_apple", physics="dapg")
    env = builder.make_env_factory(config)(seed=0)
    env.reset()
    assert env.physics.model.opt.timestep == pytest.approx(0.002)
    saved = dataclasses.asdict(config_lib.TrainConfig(task="relocate_apple"))
    assert training.config_from_dict(saved).physics == "fast"
    del saved["physics"]  # a run saved before scenes existed
    assert training.config_from_dict(saved).physics == "dapg"
