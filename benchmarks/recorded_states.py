"""Physics states recorded along episodes, and bare mj_step replayed over them.

Shared by the step benchmarks. Why recorded states: a step's cost depends on
its contacts, so a grasp is timed on the states a grasp goes through, not on a
hand flailing in the air. Each record is one control step: the full
integration state (positions, velocities, warm start, controls) before it and
the controls it applied. Replaying sets each state and times only
`mj_step(model, data, substeps)`, so a model with other solver options or
another step size is timed on the very same states.
"""

import dataclasses
import time
from typing import List

import mujoco
import numpy as np

from synergy_suite import tasks
from synergy_suite.experts import plans

STATE = mujoco.mjtState.mjSTATE_INTEGRATION
# The scripted grasp-and-carry of every benchmark and of the fidelity check: the
# default plan with its arm's gravity fed forward (no per-object setting).
TEACHER_PLAN = plans.RelocatePlan(gravity_compensation=True)


@dataclasses.dataclass
class Records:
    states: np.ndarray  # (steps, state size)
    controls: np.ndarray  # (steps, nu)
    contacts: float  # mean contacts per control step while recording
    env_seconds: np.ndarray  # per step, spent in env.step while recording (resets and
    # the policy excluded)
    actions: tuple = ()  # per episode, (steps, action size): what env_alone_step_seconds replays
    ends: tuple = ()  # per episode, the state after its last step
    seed: int = 0

    def __len__(self):
        return len(self.states)


def record(env, episodes: int, policy: str = "scripted", seed: int = 0) -> Records:
    """Records of `episodes` episodes of `env` under the scripted teacher or
    uniform random actions (seeded)."""
    model = env.physics.model.ptr
    size = mujoco.mj_stateSize(model, STATE)
    spec = env.action_spec()
    rng = np.random.RandomState(seed)
    env.random_state.seed(seed)
    states, controls, contacts, env_seconds, actions, ends = [], [], [], [], [], []
    for _ in range(episodes):
        timestep = env.reset()
        act = (plans.ScriptedRelocatePolicy(env, TEACHER_PLAN)
               if policy == "scripted" else
               lambda _: rng.uniform(spec.minimum, spec.maximum, spec.shape))
        actions.append([])
        while not timestep.last():
            action = act(timestep)
            actions[-1].append(np.array(action, np.float64))
            data = env.physics.data.ptr
            state = np.empty(size)
            mujoco.mj_getState(model, data, state, STATE)
            states.append(state)
            space = env.task.action_space
            controls.append(space.to_control(space.validate(action)))
            start = time.perf_counter()
            timestep = env.step(action)
            env_seconds.append(time.perf_counter() - start)
            contacts.append(env.physics.data.ptr.ncon)
        ends.append(np.empty(size))
        mujoco.mj_getState(model, env.physics.data.ptr, ends[-1], STATE)
    return Records(np.array(states), np.array(controls), float(np.mean(contacts)),
                   np.array(env_seconds), tuple(np.array(a) for a in actions), tuple(ends),
                   seed)


def env_alone_step_seconds(env, records: Records) -> np.ndarray:
    """Seconds of each `env.step` over the recorded episodes' actions, replayed as
    the raw bound is timed: the same resets (same seed), the same states, each
    step timed alone, nothing of the policy's between steps. Why: while
    recording, the policy's own work (the teacher's inverse kinematics) runs
    between steps and leaves the caches cold for each env.step, which a bare
    mj_step loop never sees."""
    model = env.physics.model.ptr
    env.random_state.seed(records.seed)
    seconds, clock = [], time.perf_counter
    state = np.empty(mujoco.mj_stateSize(model, STATE))
    for actions, end in zip(records.actions, records.ends):
        env.reset()
        step = env.step
        for action in actions:
            start = clock()
            step(action)
            seconds.append(clock() - start)
        mujoco.mj_getState(model, env.physics.data.ptr, state, STATE)
        if not np.array_equal(state, end):
            raise RuntimeError("the replayed episode ended elsewhere than the recorded one")
    return np.array(seconds)


def replay_step_seconds(model, records: Records, substeps: int) -> np.ndarray:
    """Seconds of each bare `mj_step(model, data, substeps)` over the records."""
    data = mujoco.MjData(model)
    seconds, clock = np.empty(len(records)), time.perf_counter
    for i, (state, control) in enumerate(zip(records.states, records.controls)):
        mujoco.mj_setState(model, data, state, STATE)
        data.ctrl[:] = control
        start = clock()
        mujoco.mj_step(model, data, substeps)
        seconds[i] = clock() - start
    return seconds


def replay_seconds(model, records: Records, substeps: int) -> float:
    """Seconds of bare `mj_step(model, data, substeps)` over the records."""
    return float(replay_step_seconds(model, records, substeps).sum())


def control_steps_per_second(model, records: Records, substeps: int,
                             repeats: int) -> float:
    """The raw bound: control steps/s of bare mj_step, best of `repeats`."""
    best = min(replay_seconds(model, records, substeps) for _ in range(repeats))
    return len(records) / best


def compiled_model(task_name: str, **task_kwargs):
    """The compiled MjModel of a task, and its substeps per control step."""
    env = tasks.load(task_name, seed=0, **task_kwargs)
    env.reset()
    return env.physics.model.ptr, substeps_of(env)


def substeps_of(env) -> int:
    return int(round(env.task.control_timestep / env.task.physics_timestep))


def machine() -> str:
    from synergy_suite import versions
    return versions.describe()


def write_report(path: str, title: str, script: str, flags_used: str, lines,
                 versions: str = ""):
    """A benchmark's printed lines as a markdown report: the command that made it,
    the machine and versions, the date, then the lines as printed."""
    from synergy_suite import fileio

    text = (f"# {title} (generated by benchmarks/{script})\n\n"
            f"Command: `python benchmarks/{script} {flags_used} --out={path}`  \n"
            f"Machine: {machine()}{versions}  \n"
            f"Date: {time.strftime('%Y-%m-%d %H:%M %Z')}\n\n```\n"
            + "\n".join(lines) + "\n```\n")
    fileio.atomic_write(path, text.encode())


def timer_shares(model, records: Records, substeps: int) -> List[tuple]:
    """(stage, share of mj_step, us per physics step) from MuJoCo's own timers."""
    data = mujoco.MjData(model)
    for state, control in zip(records.states, records.controls):
        mujoco.mj_setState(model, data, state, STATE)
        data.ctrl[:] = control
        mujoco.mj_step(model, data, substeps)
    step = data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    rows = []
    for label, timer in TIMER_STAGES:
        duration = data.timer[timer].duration
        rows.append((label, duration / step.duration, 1e6 * duration / step.number))
    rows.append(("mj_step total", 1.0, 1e6 * step.duration / step.number))
    return rows


_T = mujoco.mjtTimer
# The stages of mj_step that do not overlap (their sum is nearly the whole step).
TIMER_STAGES = (
    ("kinematics", _T.mjTIMER_POS_KINEMATICS),
    ("inertia", _T.mjTIMER_POS_INERTIA),
    ("collision: broad phase", _T.mjTIMER_COL_BROAD),
    ("collision: narrow phase", _T.mjTIMER_COL_NARROW),
    ("constraint: make", _T.mjTIMER_POS_MAKE),
    ("constraint: project", _T.mjTIMER_POS_PROJECT),
    ("velocity", _T.mjTIMER_VELOCITY),
    ("actuation", _T.mjTIMER_ACTUATION),
    ("constraint solver (incl. noslip)", _T.mjTIMER_CONSTRAINT),
    ("advance (integrator)", _T.mjTIMER_ADVANCE),
)
