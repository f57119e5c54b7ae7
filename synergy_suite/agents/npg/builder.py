"""Builds the pieces of an NPG run from a TrainConfig."""

import dataclasses
import os
from typing import Optional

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
    physics: str = "fast"  # RelocateConfig.physics
    # A scripted plan (experts.plans.RelocatePlan): the policy's action is a
    # residual added to the plan's (experts/residual.py). None: the task's own actions.
    base_plan: Optional[object] = None
    mesh: Optional[object] = None  # a tasks.MeshObject: its prop instead of `task`'s
    # The policy's action moves the last command (tasks/incremental.py), which it
    # observes; False: the action is the command. Not with a base plan.
    incremental: bool = False

    def __post_init__(self):
        if self.incremental and self.base_plan is not None:
            raise ValueError("an incremental policy moves its own last command: it cannot "
                             "also be a residual on a base plan")

    def __call__(self, seed=None):
        from synergy_suite import tasks  # imported in the worker, not at pickling
        env = tasks.load(self.task if self.mesh is None else self.mesh, seed=seed, time_limit=self.time_limit,
                         action_space=self.action_space,
                         synergy_dir=self.synergy_dir or None,
                         observe_time=self.observe_time,
                         clock_steps=self.clock_steps or None,
                         contact_cone=self.contact_cone, physics=self.physics)
        if self.incremental:
            from synergy_suite.tasks import incremental
            return incremental.IncrementalEnvironment(env)
        if self.base_plan is None:
            return env
        from synergy_suite.experts import residual
        return residual.ResidualEnvironment(env, self.base_plan)


def make_env_factory(config: TrainConfig, workdir: Optional[str] = None,
                     progress: bool = False):
    """The run's environment recipe. A residual run's environment runs the plan its
    teacher chose: read from `workdir` (teacher.json), or chosen there by trial now."""
    factory = TaskFactory(config.task, config.time_limit, config.action_space,
                          config.synergy_dir, config.observe_time, config.clock_steps,
                          config.contact_cone, config.physics, mesh=config.mesh,
                          incremental=config.incremental)
    if not config.residual:
        return factory
    if workdir is None:
        raise ValueError("a residual run acts on its teacher's plan: its environment "
                         "needs the run's workdir (teacher.json)")
    return dataclasses.replace(factory, base_plan=teacher_plan(config, factory, workdir,
                                                               progress))


def teacher_plan(config: TrainConfig, factory: TaskFactory, workdir: Optional[str],
                 progress: bool = False):
    """The run's scripted plan (experts/search.py): kept in `workdir`, or searched now on
    the run's task at its training horizon and, where the run is scored at another
    (final_time_limit), there too, with the re-grasps it is scored with."""
    from synergy_suite.experts import search
    plain = dataclasses.replace(factory, base_plan=None, incremental=False)
    horizon_factory = horizon_env = None
    if config.teacher == "search" and config.final_time_limit and not os.path.exists(
            os.path.join(workdir or "", search.FILE_NAME)):
        horizon_factory = dataclasses.replace(plain, time_limit=config.final_time_limit)
        horizon_env = horizon_factory()
    workers = config.num_actors if config.executor == "process" else 1  # this machine's
    return search.make_plan(workdir, plain(), config.teacher, config.seed, progress=progress,
                            search=search.SEARCH.scaled(config.search_budget),
                            horizon_env=horizon_env, retries=config.final_retries,
                            factory=plain, horizon_factory=horizon_factory, workers=workers)


def environment_shapes(env):
    """(observation size, action size) of a dm_env environment."""
    return acting.observation_size(env.observation_spec()), int(env.action_spec().shape[0])


def make_learner(config: TrainConfig, obs_dim: int, action_dim: int):
    from synergy_suite.agents.npg import learning  # JAX: the learner side only
    npg = config.npg
    # A zero output at the start: a residual policy is its teacher, an incremental one
    # holds the hand (a small constant output would add up, step after step).
    if config.residual or config.incremental:
        npg = dataclasses.replace(npg, last_layer_scale=0.0)
    return learning.NPGLearner(obs_dim, action_dim, config.time_limit, npg, config.seed)
