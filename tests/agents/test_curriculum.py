"""The start-state curriculum: its schedule, its starts and a real run that resumes."""

import dataclasses

import numpy as np
import pytest

from synergy_suite.agents import executors
from synergy_suite.agents.npg import acting, builder, curriculum, training
from synergy_suite.agents.npg.config import TrainConfig, recipe_config
from synergy_suite.tasks import start_states


def test_the_schedule_moves_only_when_success_reaches_the_threshold():
    schedule = curriculum.Schedule(stages=4, threshold=0.5)
    assert [schedule.window(k) for k in range(4)] == [
        (0.75, 1.0), (0.5, 0.75), (0.25, 0.5), (0.0, 0.25)]
    assert schedule.next_stage(0, 0.49) == 0
    assert schedule.next_stage(0, 0.5) == 1
    assert schedule.next_stage(2, 1.0) == 3
    assert schedule.next_stage(3, 1.0) == 3  # the last stage: the task's own states
    for stages, threshold in ((1, 0.5), (3, 0.0), (3, 1.5)):
        with pytest.raises(ValueError):
            curriculum.Schedule(stages, threshold)


def _trajectories(lengths):
    states = [[start_states.StartState(np.array([t, i], float), np.zeros(3), False)
               for i in range(n)] for t, n in enumerate(lengths)]
    return start_states.Trajectories(states, every=1, info={})


def test_starts_lie_in_the_stages_window_and_depend_on_seed_and_iteration_only():
    trajectories = _trajectories([11, 21])
    schedule = curriculum.Schedule(stages=3, threshold=0.5)
    starts = curriculum.episode_starts(trajectories, schedule, 0, 1, 4, 50)
    for state in starts:
        trajectory, index = state.physics
        fraction = index / (len(trajectories.states[int(trajectory)]) - 1)
        assert 2 / 3 - 0.05 <= fraction <= 1.0
    again = curriculum.episode_starts(trajectories, schedule, 0, 1, 4, 50)
    assert all(a.equals(b) for a, b in zip(starts, again))
    other = curriculum.episode_starts(trajectories, schedule, 0, 1, 5, 50)
    assert not all(a.equals(b) for a, b in zip(starts, other))
    assert curriculum.episode_starts(trajectories, schedule, 2, 1, 4, 5) == [None] * 5


def test_a_curriculum_config_is_checked():
    assert recipe_config("curriculum").curriculum_stages == 6
    assert not recipe_config("curriculum").residual
    for bad in (dict(curriculum_stages=1), dict(curriculum_stages=3, residual=True),
                dict(curriculum_stages=3, curriculum_threshold=0.0),
                dict(curriculum_stages=3, curriculum_episodes=0)):
        with pytest.raises(ValueError):
            TrainConfig(task="relocate_apple", **bad)


class _Succeeding(executors.LocalExecutor):
    """Real episodes; those of the training iterations in `iterations` (1-based) are
    marked successful, so that the schedule has a reason to move."""

    def __init__(self, factory, iterations, first_iteration=1):
        super().__init__(factory)
        self._iterations, self._next = set(iterations), first_iteration
        self.first_observations = []  # of each training iteration's episodes

    def collect(self, snapshot, seeds, deterministic=False):
        episodes = super().collect(snapshot, seeds, deterministic)
        if deterministic:  # an evaluation: left as it is
            return episodes
        iteration, self._next = self._next, self._next + 1
        self.first_observations.append([e.observations[0] for e in episodes])
        if iteration in self._iterations:
            episodes = [dataclasses.replace(e, success=True) for e in episodes]
        return episodes


def _curriculum_run(tmp_path, name, succeed=(), first_iteration=1, **overrides):
    fields = dict(task="relocate_apple", action_space="joints", seed=1, iterations=4,
                  episodes_per_iteration=3, time_limit=200, executor="local", eval_every=4,
                  eval_episodes=1, checkpoint_every=2, curriculum_stages=3,
                  curriculum_threshold=0.3, curriculum_episodes=3, curriculum_every=20)
    fields.update(overrides)
    config = TrainConfig(**fields)
    factory = builder.make_env_factory(config)
    return training.TrainingLoop(config, str(tmp_path / name), factory,
                                 _Succeeding(factory, succeed, first_iteration),
                                 progress=False)


@pytest.mark.heavy
def test_a_run_starts_from_the_teachers_states_follows_its_schedule_and_resumes(tmp_path):
    loop = _curriculum_run(tmp_path, "straight", succeed=(2,))
    env = builder.make_env_factory(TrainConfig(task="relocate_apple", action_space="joints"))()
    saved = start_states.load(tmp_path / "straight" / curriculum.FILE_NAME,
                              start_states.state_size(env.physics))
    assert saved.info == dict(episodes=3, successful=len(saved.states)) and saved.states
    assert all(len(t) == 10 for t in saved.states)  # 200 steps, a snapshot every 20
    history = loop.run()
    # Stage 1 until iteration 2 reaches the threshold, then stage 2 (the real episodes
    # of an untrained policy never relocate the object, so it stays there).
    assert [r["curriculum_stage"] for r in history] == [1, 1, 2, 2]
    assert [r["start_fraction"] for r in history] == pytest.approx([2 / 3, 2 / 3, 1 / 3, 1 / 3])
    assert [r["success_rate"] for r in history] == [0.0, 1.0, 0.0, 0.0]
    assert loop.stage == 1
    # The episodes began where the teacher's did, at the drawn snapshots: not in the
    # seeds' own initial states, whose hand sits at home far from the object.
    starts = curriculum.episode_starts(saved, loop.schedule, 0, 1, 0, 3)
    own = builder.make_env_factory(TrainConfig(task="relocate_apple", action_space="joints",
                                               time_limit=200))()
    for observation, start, seed in zip(loop._executor.first_observations[0], starts,
                                        acting.episode_seeds(1, 0, 3)):
        acting.seed_environment(own, seed)
        own.task.start_next_episode_at(start)
        np.testing.assert_array_equal(observation, acting.flatten_observation(
            own.reset().observation))
        acting.seed_environment(own, seed)
        assert not np.array_equal(observation, acting.flatten_observation(
            own.reset().observation))

    crashed = _curriculum_run(tmp_path, "resumed", succeed=(2,))
    crashed.run(stop_after=3)  # the checkpoint is at iteration 2, in stage 2
    resumed = _curriculum_run(tmp_path, "resumed", succeed=(2,), first_iteration=3)
    assert resumed.iteration == 2
    again = resumed.run()
    keys = ("success_rate", "mean_return", "curriculum_stage", "start_fraction")
    assert [[r[k] for k in keys] for r in again] == [[r[k] for k in keys] for r in history]
    assert resumed.stage == loop.stage

    (tmp_path / "resumed" / curriculum.FILE_NAME).write_bytes(b"")  # emptied by a crash
    with pytest.raises(training.CheckpointError, match="not a readable start-state file"):
        _curriculum_run(tmp_path, "resumed")


@pytest.mark.heavy
def test_an_incremental_run_starts_at_zero_and_records_its_teacher_on_the_plain_task(
        tmp_path):
    from synergy_suite.tasks import incremental
    loop = _curriculum_run(tmp_path, "incremental", incremental=True, iterations=1,
                           eval_every=1)
    plain = builder.make_env_factory(TrainConfig(task="relocate_apple", action_space="joints",
                                                 time_limit=200))()
    saved = start_states.load(tmp_path / "incremental" / curriculum.FILE_NAME,
                              start_states.state_size(plain.physics))
    # The plan drove the task's own commands (through increments it would relocate nothing).
    assert saved.info["successful"] >= 1
    loop.run()
    starts = curriculum.episode_starts(saved, loop.schedule, 0, 1, 0, 3)
    own = incremental.IncrementalEnvironment(plain)
    for observation, start, seed in zip(loop._executor.first_observations[0], starts,
                                        acting.episode_seeds(1, 0, 3)):
        acting.seed_environment(own, seed)
        own.task.start_next_episode_at(start)
        expected = acting.flatten_observation(own.reset().observation)
        np.testing.assert_array_equal(observation, expected)
        np.testing.assert_array_equal(observation[-30:], own.command)  # last_command
    fresh = builder.make_learner(loop._config, loop._obs_dim, loop._action_dim)
    policy = acting.NumpyPolicy(fresh.get_variables(["policy"])[0])
    assert not policy.mean(expected).any()  # a fresh policy holds the hand: zero output
    with pytest.raises(ValueError, match="incremental"):
        TrainConfig(task="relocate_apple", incremental=True, residual=True)
