"""A composer.Environment that skips composer's per-substep bookkeeping.

Profiled on the relocate tasks (then 5 substeps per control step), composer spent
about 12 us per substep in `physics.step()` (a context manager checking
MuJoCo's warnings, hook dispatch) and about 23 us per control step in its
observation updater (update schedules, buffer entries), together a quarter of
the step. When nothing can observe the intermediate substeps (no substep hooks
on the task, any entity or as extra hooks) and every enabled observable is
composer's default kind (buffer 1, no delay, update every step, no aggregator),
this environment advances all substeps with the same MuJoCo calls regrouped
and evaluates each observable once after the last one, which is exactly what
composer would return: tests compare whole trajectories bit for bit. Anything
else falls back to composer's own loop. A task may also offer
`fused_hooks(physics)` (relocate.FusedHooks): its step hooks, reward and
observation as closures over the physics, addresses resolved once. They are
used for an episode only where nothing else hooks the step, the task's class
overrides none of the methods they stand for, and their observation equals
composer's first observation of that episode: names, order, dtypes and bits.
"""

import collections
import math

import dm_env
import mujoco
import numpy as np
from absl import logging
from dm_control import composer
from dm_control.rl import control

_SUBSTEP_HOOKS = ("before_substep", "after_substep")
_MID, _LAST = dm_env.StepType.MID, dm_env.StepType.LAST


def _timestep(fields) -> dm_env.TimeStep:
    """dm_env.TimeStep(*fields), without the named tuple's Python-level __new__
    (a third of its cost, paid on every step)."""
    return tuple.__new__(dm_env.TimeStep, fields)

# What a task's fused_hooks stand for; a subclass overriding one falls back to them.
_FUSED_METHODS = ("before_step", "after_step", "get_reward", "get_discount",
                  "should_terminate_episode")


def _overrides(obj, base, hook):
    return getattr(type(obj), hook) is not getattr(base, hook)


class BatchedSubstepEnvironment(composer.Environment):
    """composer.Environment, with substeps batched whenever that is invisible."""

    def __init__(self, task, *args, **kwargs):
        self._has_extra_substep_hooks = False
        self._task_hooks_only = False
        self._fused = None  # the task's fused hooks, where this episode can use them
        self._batch_substeps = False  # decided at each reset
        super().__init__(task, *args, **kwargs)

    def add_extra_hook(self, hook_name, hook_callable):
        if hook_name in _SUBSTEP_HOOKS:
            self._has_extra_substep_hooks = True
            self._batch_substeps = False  # from this step on, not only from the next reset
        self._task_hooks_only = False  # until the next reset looks again
        self._fused = None
        super().add_extra_hook(hook_name, hook_callable)

    def substeps_batchable(self) -> bool:
        """True if no hook or observable can see the physics between substeps."""
        if self._has_extra_substep_hooks or not self._legacy_step:
            return False
        if any(_overrides(self._task, composer.Task, h) for h in _SUBSTEP_HOOKS):
            return False
        for entity in self._task.root_entity.iter_entities():
            if any(_overrides(entity, composer.Entity, h) for h in _SUBSTEP_HOOKS):
                return False
        for obs in self._task.observables.values():
            # Composer samples such observables only after the last substep.
            if obs.enabled and not (obs.update_interval in (None, 1)
                                    and obs.delay in (None, 0)
                                    and obs.buffer_size in (None, 1)
                                    and obs.aggregator is None):
                return False
        return True

    def reset(self):
        # Checked per episode: a user may enable observables between episodes.
        timestep = super().reset()
        self._observation_plan = self._make_observation_plan(timestep.observation)
        self._batch_substeps = (
            self._observation_plan is not None and self.substeps_batchable()
            and self._physics.model.opt.integrator != mujoco.mjtIntegrator.mjINT_RK4)
        self._model_ptr, self._data_ptr = self._physics.model.ptr, self._physics.data.ptr
        self._warnings = self._data_ptr.warning.number
        # With no entity or extra hooks, the task's own step hooks are called directly
        # (composer's dispatcher would only add its step counter for logging).
        self._task_hooks_only = not any(
            hook.entity_hooks or hook.extra_hooks
            for hook in (self._hooks._before_step, self._hooks._after_step))
        self._fused = (self._checked_fusion(timestep.observation) if self._batch_substeps
                       else None)
        return timestep

    def _make_observation_plan(self, first_observation):
        """(name, callable, dtype) per enabled observable, in composer's order.

        None when the plan would not reproduce composer's observation exactly.
        """
        if not self._strip_singleton_obs_buffer_dim:
            return None
        # The physics itself, not composer's weakref proxy: every attribute
        # access through the proxy costs extra, and the plan dies with the episode.
        plan = [(name, obs.observation_callable(self._physics, self._random_state),
                 first_observation[name].dtype)
                for name, obs in self._task.observables.items()
                if obs.enabled and name in first_observation]
        if [name for name, _, _ in plan] != list(first_observation):
            return None
        return plan

    def _checked_fusion(self, first_observation):
        """The task's fused hooks if they stand for exactly what composer would run,
        else None."""
        make = getattr(self._task, "fused_hooks", None)
        if (make is None or self._observation_plan is None or not self._task_hooks_only
                or self._task_overrides_fused_methods()):
            return None
        fused = make(self._physics)
        if fused is None:
            return None
        candidate = fused.observe()
        if list(candidate) != list(first_observation):
            return None
        for name, value in candidate.items():
            expected = first_observation[name]
            if not (isinstance(value, np.ndarray) and value.dtype == expected.dtype
                    and value.shape == expected.shape
                    and value.tobytes() == expected.tobytes()):
                return None
        return fused

    def _task_overrides_fused_methods(self) -> bool:
        """Whether the task's class replaces a method its fused hooks stand for."""
        cls = type(self._task)
        owner = next(c for c in cls.__mro__ if "fused_hooks" in vars(c))
        return any(getattr(cls, name) is not getattr(owner, name) for name in _FUSED_METHODS)

    def _observe(self):
        return collections.OrderedDict(
            [(name, np.array(fn(), dtype=dtype)) for name, fn, dtype in self._observation_plan])

    def _step_physics(self):
        """dm_control's legacy step over all substeps, in three MuJoCo calls.

        (step2, (step1, step2) x (n-1), step1) is composer's per-substep
        sequence (step2, step1) x n, regrouped; kinematics end up to date.
        """
        model, data, warnings = self._model_ptr, self._data_ptr, self._warnings
        before = warnings.tobytes()  # bytes compare: 10x cheaper than array_equal
        mujoco.mj_step2(model, data)
        if self._n_sub_steps > 1:
            mujoco.mj_step(model, data, self._n_sub_steps - 1)
        mujoco.mj_step1(model, data)
        if warnings.tobytes() != before:
            new = warnings > np.frombuffer(before, dtype=warnings.dtype)
            names = np.compress(new, list(mujoco.mjtWarning.__members__))
            raise control.PhysicsError(
                f"Physics state is invalid. Warning(s) raised: {', '.join(names)}")

    def step(self, action):
        fused = self._fused
        if fused is not None and not self._reset_next_step:
            # _fused_step inlined: the common case pays no extra call.
            fused.before_step(action)
            try:
                self._step_physics()
            except control.PhysicsError as e:
                return self._divergent_fused_step(e)
            reward, discount, terminating = fused.after_step()
            if terminating or (self._time_limit != math.inf
                               and self._physics.time() >= self._time_limit):
                self._reset_next_step = True
                return _timestep((_LAST, reward, discount, fused.observe()))
            return _timestep((_MID, reward, discount, fused.observe()))
        if self._reset_next_step or not self._batch_substeps:
            return super().step(action)
        physics, task = self._physics, self._task
        if self._task_hooks_only:
            task.before_step(physics, action, self._random_state)
        else:
            self._hooks.before_step(physics, action, self._random_state)
        try:
            self._step_physics()
            divergent = False
        except control.PhysicsError as e:
            if self._raise_exception_on_physics_error:
                raise
            logging.warning(e)
            divergent = True
        if self._task_hooks_only:
            task.after_step(physics, self._random_state)
        else:
            self._hooks.after_step(physics, self._random_state)

        if divergent:
            reward, discount, terminating = 0.0, 0.0, True
        else:
            reward = task.get_reward(physics)
            discount = task.get_discount(physics)
            terminating = (task.should_terminate_episode(physics)
                           or (self._time_limit != math.inf
                               and self._physics.time() >= self._time_limit))
        observation = self._observe()
        if terminating:
            self._reset_next_step = True
            return dm_env.TimeStep(dm_env.StepType.LAST, reward, discount, observation)
        return dm_env.TimeStep(dm_env.StepType.MID, reward, discount, observation)

    def _divergent_fused_step(self, error):
        """The fused step's ending where the physics diverged, as composer ends it."""
        if self._raise_exception_on_physics_error:
            raise error
        logging.warning(error)
        self._fused.after_step()  # the task's bookkeeping still runs, as in composer
        self._reset_next_step = True
        return dm_env.TimeStep(dm_env.StepType.LAST, 0.0, 0.0, self._fused.observe())


def make(task: composer.Task, seed=None) -> composer.Environment:
    """A fast composer environment around any task.

    The MJCF is compiled once, not at every reset (composer's default, which
    cost half of a prototype's time), since nothing in an episode changes the
    model's structure; the task counts its own control steps, so composer's
    float time limit is off.
    """
    return BatchedSubstepEnvironment(
        task, time_limit=math.inf, random_state=seed,
        recompile_mjcf_every_episode=False, strip_singleton_obs_buffer_dim=True,
        raise_exception_on_physics_error=False)
