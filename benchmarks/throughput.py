"""Control steps per second of every relocate task against its raw MuJoCo bound.

For each task, in one run and interleaved: the composer environment with
uniform random actions; the raw bound (`mujoco.mj_step(model, data, 5)` on the
same compiled model, replaying the same controls from the same initial states,
since contacts change the cost of a step); and Gymnasium-Robotics'
AdroitHandRelocate-v1 with random actions against its own raw bound. The best
of --repeats rounds is kept, to suppress noise from other processes.

    python benchmarks/throughput.py            # all tasks
    python benchmarks/throughput.py --tasks=relocate_apple --episodes=2
    python benchmarks/throughput.py --out=results/throughput.md   # also write the table
"""

import os
import platform
import time

import mujoco
import numpy as np
from absl import app, flags

from synergy_suite import fileio, tasks

_TASKS = flags.DEFINE_list("tasks", list(tasks.ALL), "Tasks to measure.")
_EPISODES = flags.DEFINE_integer("episodes", 3, "Episodes per measurement.")
_REPEATS = flags.DEFINE_integer("repeats", 3, "Rounds; the fastest is kept.")
_GYM = flags.DEFINE_bool("gymnasium", True, "Also measure AdroitHandRelocate-v1.")
_OUT = flags.DEFINE_string("out", None, "Also write the printed table, with the machine "
                           "and versions, to this markdown file.")


def _time_env(env, initial_seeds, actions):
    """Seconds spent in env.step (resets excluded) and the initial states seen."""
    elapsed, states = 0.0, []
    for seed, episode_actions in zip(initial_seeds, actions):
        env.random_state.seed(seed)  # the same episodes every round
        env.reset()
        states.append(env.physics.get_state().copy())
        start = time.perf_counter()
        for action in episode_actions:
            env.step(action)
        elapsed += time.perf_counter() - start
    return elapsed, states


def _physics_state(model, data):
    state = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_PHYSICS))
    mujoco.mj_getState(model, data, state, mujoco.mjtState.mjSTATE_PHYSICS)
    return state


def _time_raw(model, states, controls, n_sub_steps):
    """Seconds of bare mj_step over the same controls from the same states."""
    data = mujoco.MjData(model)
    elapsed = 0.0
    for state, episode_controls in zip(states, controls):
        mujoco.mj_resetData(model, data)
        mujoco.mj_setState(model, data, state, mujoco.mjtState.mjSTATE_PHYSICS)
        mujoco.mj_forward(model, data)
        start = time.perf_counter()
        for ctrl in episode_controls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data, n_sub_steps)
        elapsed += time.perf_counter() - start
    return elapsed


def measure_task(name, episodes, repeats, seed=0):
    env = tasks.load(name, seed=seed)
    env.reset()
    steps = env.task.config.time_limit
    rng = np.random.RandomState(seed)
    spec = env.action_spec()
    actions = rng.uniform(spec.minimum, spec.maximum, (episodes, steps) + spec.shape)
    controls = np.array([[env.task.action_space.to_control(a) for a in ep] for ep in actions])
    model = env.physics.model.ptr
    n_sub = int(round(env.task.control_timestep / env.task.physics_timestep))
    seeds = list(range(1000, 1000 + episodes))
    env_best = raw_best = np.inf
    for _ in range(repeats):
        env_time, states = _time_env(env, seeds, actions)
        raw_time = _time_raw(model, states, controls, n_sub)
        env_best, raw_best = min(env_best, env_time), min(raw_best, raw_time)
    total = episodes * steps
    return total / env_best, total / raw_best


def measure_gymnasium(episodes, repeats, seed=0, steps=200):
    import gymnasium
    import gymnasium_robotics  # registers the Adroit environments

    gymnasium.register_envs(gymnasium_robotics)
    env = gymnasium.make("AdroitHandRelocate-v1", max_episode_steps=steps)
    env.action_space.seed(seed)
    actions = np.array([[env.action_space.sample() for _ in range(steps)]
                        for _ in range(episodes)])
    base = env.unwrapped
    model, n_sub = base.model, base.frame_skip
    env_best = raw_best = np.inf
    for _ in range(repeats):
        elapsed, states, controls = 0.0, [], []
        for e in range(episodes):
            env.reset(seed=seed + e)
            states.append(_physics_state(model, base.data))
            episode_controls = []
            start = time.perf_counter()
            for action in actions[e]:
                env.step(action)
                episode_controls.append(base.data.ctrl.copy())
            elapsed += time.perf_counter() - start
            controls.append(episode_controls)
        raw = _time_raw(model, states, controls, n_sub)
        env_best, raw_best = min(env_best, elapsed), min(raw_best, raw)
    env.close()
    return episodes * steps / env_best, episodes * steps / raw_best


def _machine():
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(l.split(":", 1)[1].strip() for l in f if l.startswith("model name"))
    except (OSError, StopIteration):
        pass
    from importlib.metadata import version
    return (f"{os.cpu_count()} cores, {cpu}; Python {platform.python_version()}, "
            f"MuJoCo {mujoco.__version__}, dm_control {version('dm-control')}")


def main(argv):
    del argv
    lines = []

    def emit(line):
        print(line, flush=True)
        lines.append(line)

    emit(f"{'task':24s} {'env steps/s':>12s} {'raw bound':>10s} {'ratio':>6s}")
    ratios, rates = [], []
    for name in _TASKS.value:
        env_rate, raw_rate = measure_task(name, _EPISODES.value, _REPEATS.value)
        ratios.append(env_rate / raw_rate)
        rates.append(env_rate)
        emit(f"{name:24s} {env_rate:12.0f} {raw_rate:10.0f} {env_rate / raw_rate:6.3f}")
    emit(f"{'mean':24s} {np.mean(rates):12.0f} {'':10s} {np.mean(ratios):6.3f}"
         f"   (target >= 0.9 of the raw bound)")
    if _GYM.value:
        gym_rate, gym_raw = measure_gymnasium(_EPISODES.value, _REPEATS.value)
        emit(f"{'gymnasium Relocate-v1':24s} {gym_rate:12.0f} {gym_raw:10.0f} "
             f"{gym_rate / gym_raw:6.3f}")
        emit(f"synergy_suite mean steps/s / gymnasium steps/s: "
             f"{np.mean(rates) / gym_rate:.3f}")
    if _OUT.value:
        flags_used = (f"--episodes={_EPISODES.value} --repeats={_REPEATS.value}"
                      + ("" if _GYM.value else " --nogymnasium")
                      + ("" if list(_TASKS.value) == list(tasks.ALL)
                         else f" --tasks={','.join(_TASKS.value)}"))
        text = ("# Throughput (generated by benchmarks/throughput.py)\n\n"
                f"Command: `python benchmarks/throughput.py {flags_used} --out={_OUT.value}`  \n"
                f"Machine: {_machine()}  \n"
                f"Date: {time.strftime('%Y-%m-%d %H:%M %Z')}\n\n```\n"
                + "\n".join(lines) + "\n```\n")
        fileio.atomic_write(_OUT.value, text.encode())


if __name__ == "__main__":
    app.run(main)
