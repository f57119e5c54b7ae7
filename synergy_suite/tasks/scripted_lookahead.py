"""A scripted teacher that picks its plan per episode by simulating the candidates.

Why: one plan per run succeeds only where its grasp suits the object's random
pose; on the camera and the hammer no single plan lifts the object in more
than half the episodes, yet different plans succeed on different episodes
(about three times as many episodes are won by some finalist of the teacher's
trials as by the best one). The privileged teacher may look ahead: at an
episode's first step it copies the whole MuJoCo state into a second
environment of the same task, plays the candidate plans there in their rank
order, and follows the first that relocates the object (else the one with the
highest return). MuJoCo is deterministic, so the episode then unfolds as
simulated: the prediction is exact, and tests check it.
"""

import dataclasses
from typing import Optional, Tuple

import mujoco
import numpy as np

from synergy_suite.tasks import scripted_policy

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION  # qpos, qvel, act, ctrl, warm start, time...


@dataclasses.dataclass(frozen=True)
class PlanSequence:
    """Candidate plans in rank order, for a LookaheadPolicy."""
    plans: Tuple[scripted_policy.RelocatePlan, ...]

    def __post_init__(self):
        if not self.plans:
            raise ValueError("a plan sequence needs at least one plan")


@dataclasses.dataclass(frozen=True)
class Prediction:
    """What the lookahead foresaw for the plan it follows."""
    index: int
    success: bool
    episode_return: float
    simulated_steps: int  # all candidates' steps this episode


def copy_episode_state(source_env, target_env):
    """Puts `target_env` (a reset environment of the same task) in `source_env`'s
    physics state, target site included (the target lives in the model)."""
    source, target = source_env.physics, target_env.physics
    state = np.empty(mujoco.mj_stateSize(source.model.ptr, _STATE))
    mujoco.mj_getState(source.model.ptr, source.data.ptr, state, _STATE)
    sizes = [(m.nq, m.nv, m.nu, m.ngeom) for m in (target.model, source.model)]
    if sizes[0] != sizes[1]:
        raise ValueError("the simulator is not an environment of the same task: "
                         f"(nq, nv, nu, ngeom) {sizes[0]} vs {sizes[1]}")
    mujoco.mj_setState(target.model.ptr, target.data.ptr, state, _STATE)
    target.bind(target_env.task.target_site).pos = source.bind(source_env.task.target_site).pos
    target.forward()


class LookaheadPolicy:
    """Callable from a TimeStep to an action of `env`'s action space.

    `simulator`: a second environment of the same task (and action space); it is
    reset and stepped at every first TimeStep. `prediction` says what the
    current episode will bring.
    """

    def __init__(self, env, sequence: PlanSequence, simulator):
        if simulator is env:
            raise ValueError("the lookahead needs its own simulator environment")
        self._env, self._sim = env, simulator
        self._plans = tuple(sequence.plans)
        self._policy: Optional[scripted_policy.ScriptedRelocatePolicy] = None
        self.prediction: Optional[Prediction] = None

    def _choose(self) -> Prediction:
        best, steps = None, 0
        for index, plan in enumerate(self._plans):
            timestep = self._sim.reset()
            copy_episode_state(self._env, self._sim)
            policy = scripted_policy.ScriptedRelocatePolicy(self._sim, plan)
            total = 0.0
            while not timestep.last():
                timestep = self._sim.step(policy(timestep))
                total += timestep.reward
                steps += 1
            success = bool(self._sim.task.episode_success)
            if best is None or (success, total) > (best[1], best[2]):
                best = (index, success, total)
            if success:
                break
        return Prediction(best[0], best[1], best[2], steps)

    def __call__(self, timestep) -> np.ndarray:
        if timestep.first():
            self.prediction = self._choose()
            self._policy = scripted_policy.ScriptedRelocatePolicy(
                self._env, self._plans[self.prediction.index])
        return self._policy(timestep)
