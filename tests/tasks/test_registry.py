import pytest
from dm_control import composer

from synergy_suite import tasks


def test_all_lists_the_six_paper_tasks():
    assert tasks.ALL == tuple(f"relocate_{o}" for o in
                              ("apple", "banana", "flashlight", "camera", "lightbulb", "hammer"))
    assert tasks.TAGS["paper"] == tasks.ALL
    assert tasks.TAGS["relocate"] == tasks.ALL
    assert tasks.TAGS["hammer"] == ("relocate_hammer",)


def test_unknown_task_lists_the_known_ones():
    with pytest.raises(ValueError, match="unknown task 'relocate_pear'.*relocate_apple"):
        tasks.load("relocate_pear")


def test_bad_task_kwargs_name_the_accepted_ones():
    with pytest.raises(TypeError, match="accepted: action_space, synergy_dir, time_limit"):
        tasks.load("relocate_apple", time_limt=10)
    with pytest.raises(ValueError, match="time_limit must be a positive"):
        tasks.load("relocate_apple", time_limit=0)
    with pytest.raises(ValueError, match="unknown action space 'fingers'.*joints"):
        tasks.load("relocate_apple", action_space="fingers")


def test_load_returns_a_composer_environment_with_config():
    env = tasks.load("relocate_banana", seed=1, time_limit=7, success_steps=3)
    assert isinstance(env, composer.Environment)
    assert env.task.config.time_limit == 7 and env.task.config.success_steps == 3
    timestep = env.reset()
    steps = 0
    while True:
        timestep = env.step(env.action_spec().generate_value())
        steps += 1
        if timestep.last():
            break
    assert steps == 7
