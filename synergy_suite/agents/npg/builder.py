"""Builds the pieces of an NPG run from a TrainConfig."""

import dataclasses

from synergy_suite.agents.npg import acting
from synergy_suite.agents.npg.config import TrainConfig


@dataclasses.dataclass(frozen=True)
class TaskFactory:
    """Picklable recipe for a registered task's environment (one per actor)."""
    task: str
    time_limit: int
    action_space: str = "joints"
    synergy_dir: str = ""  # "" = the shipped bundles
    observe_time: bool = False
    clock_steps: int = 0  # 0: time_limit
    contact_cone: str = "pyramidal"

    def __call__(self, seed=None):
        from synergy_suite import tasks  # imported in the worker, not at pickling
        return tasks.load(self.task, seed=seed, time_limit=self.time_limit,
                          action_space=self.action_space,
                          synergy_dir=self.synergy_dir or None,
                          observe_time=self.observe_time,
                          clock_steps=self.clock_steps or None,
                          contact_cone=self.contact_cone)


def make_env_factory(config: TrainConfig):
    return TaskFactory(config.task, config.time_limit, config.action_space,
                       config.synergy_dir, config.observe_time, config.clock_steps,
                       config.contact_cone)


def environment_shapes(env):
    """(observation size, action size) of a dm_env environment."""
    return acting.observation_size(env.observation_spec()), int(env.action_spec().shape[0])


def make_learner(config: TrainConfig, obs_dim: int, action_dim: int):
    from synergy_suite.agents.npg import learning  # JAX: the learner side only
    return learning.NPGLearner(obs_dim, action_dim, config.time_limit, config.npg,
                               config.seed)
