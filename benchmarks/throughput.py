"""Control steps per second: the old scene's raw bound, the new one's, the environment's.

For every task, in one run and in interleaved rounds (each step counted at its
fastest of --repeats, so a noisy moment hits every column alike), and for two kinds of
episode: uniform random actions, and the scripted grasp-and-carry teacher
(benchmarks/recorded_states.py), where the hand holds the object and contacts
cost the most:
- env: `env.step` of the task in the new default scene (resets and the
  policy's own time excluded), recording every state it passes;
- env alone: `env.step` over those episodes' actions again from the same
  resets (the recorded end states are checked), each step timed as the raw
  bounds are: nothing of the policy's runs between steps;
- new raw: bare `mj_step(model, data, substeps)` of the new scene's compiled
  model over those same states and controls;
- old raw: the same over the old scene's model (`physics=dapg`, 5 substeps).
Then Gymnasium-Robotics' AdroitHandRelocate-v1 under random actions, against
its own raw bound.

    python benchmarks/throughput.py --out=results/throughput.md
    python benchmarks/throughput.py --tasks=relocate_apple --episodes=1 --repeats=1
"""

import time

import numpy as np
from absl import app, flags

import recorded_states as rs
from synergy_suite import cli, tasks

_TASKS = flags.DEFINE_list("tasks", list(tasks.ALL), "Tasks to measure.")
_EPISODES = flags.DEFINE_integer("episodes", 2, "Episodes per task and kind.")
_REPEATS = flags.DEFINE_integer("repeats", 5, "Interleaved rounds; each step's fastest is "
                               "kept.")
_GYM = flags.DEFINE_bool("gymnasium", True, "Also measure AdroitHandRelocate-v1.")
_OUT = flags.DEFINE_string("out", None, "Also write the printed report, with the machine "
                           "and versions, to this markdown file.")
KINDS = ("random", "scripted")
# The targets, checked in the summary.
NEW_OVER_OLD = {"scripted": 2.0, "random": 1.5}
ENV_OVER_RAW = 0.9


def measure_task(name, episodes, repeats):
    """{kind: (env, new raw, old raw, env alone)} in control steps/s.

    All four are timed step by step on the same states in every round (the
    recordings are seeded), and each step counts at its fastest round: a noisy
    moment on a shared machine then spoils one round of a few steps, not a
    whole column, and every column alike.
    """
    env = tasks.load(name, seed=0)
    env.reset()
    new_model, new_substeps = env.physics.model.ptr, rs.substeps_of(env)
    old_model, old_substeps = rs.compiled_model(name, physics="dapg")
    best = {kind: None for kind in KINDS}
    for _ in range(repeats):
        for kind in KINDS:
            records = rs.record(env, episodes, kind)
            times = np.stack([records.env_seconds,
                              rs.replay_step_seconds(new_model, records, new_substeps),
                              rs.replay_step_seconds(old_model, records, old_substeps),
                              rs.env_alone_step_seconds(env, records)])
            best[kind] = times if best[kind] is None else np.minimum(best[kind], times)
    return {kind: tuple(best[kind].shape[1] / best[kind].sum(axis=1)) for kind in KINDS}


def measure_gymnasium(episodes, repeats, seed=0, steps=200):
    """(env steps/s, raw bound) of AdroitHandRelocate-v1 under random actions."""
    import mujoco
    import gymnasium
    import gymnasium_robotics  # registers the Adroit environments

    gymnasium.register_envs(gymnasium_robotics)
    env = gymnasium.make("AdroitHandRelocate-v1", max_episode_steps=steps)
    env.action_space.seed(seed)
    actions = np.array([[env.action_space.sample() for _ in range(steps)]
                        for _ in range(episodes)])
    base = env.unwrapped
    model, substeps = base.model, base.frame_skip
    size = mujoco.mj_stateSize(model, rs.STATE)
    env_best = raw_best = None  # per step, the fastest round (as measure_task)
    for _ in range(repeats):
        env_seconds, states, controls = [], [], []
        for e in range(episodes):
            env.reset(seed=seed + e)
            for action in actions[e]:
                state = np.empty(size)
                mujoco.mj_getState(model, base.data, state, rs.STATE)
                start = time.perf_counter()
                env.step(action)
                env_seconds.append(time.perf_counter() - start)
                states.append(state)
                controls.append(base.data.ctrl.copy())
        records = rs.Records(np.array(states), np.array(controls), 0.0, np.array(env_seconds))
        raw_seconds = rs.replay_step_seconds(model, records, substeps)
        env_best = (records.env_seconds if env_best is None
                    else np.minimum(env_best, records.env_seconds))
        raw_best = raw_seconds if raw_best is None else np.minimum(raw_best, raw_seconds)
    env.close()
    return len(env_best) / env_best.sum(), len(raw_best) / raw_best.sum()


def main(argv):
    del argv
    lines = []

    def emit(line=""):
        print(line, flush=True)
        lines.append(line)

    emit(f"{'task':22s} {'episodes':9s} {'old raw':>8s} {'new raw':>8s} {'new/old':>8s} "
         f"{'env':>7s} {'env/new raw':>11s} {'env alone':>9s} {'alone/new raw':>13s}")
    rates = {}
    for name in _TASKS.value:
        rates[name] = measure_task(name, _EPISODES.value, _REPEATS.value)
        for kind in KINDS:
            env_rate, new_raw, old_raw, alone = rates[name][kind]
            emit(f"{name:22s} {kind:9s} {old_raw:8.0f} {new_raw:8.0f} "
                 f"{new_raw / old_raw:8.2f} {env_rate:7.0f} {env_rate / new_raw:11.3f} "
                 f"{alone:9.0f} {alone / new_raw:13.3f}")
    emit("(control steps/s; old raw: mj_step x 5 in the dapg scene; new raw: mj_step x 2 in "
         "the default scene; both on the states env passed through; env: with the policy "
         "between steps; env alone: the same actions again, nothing between steps; each step "
         "timed alone and counted at its fastest of the rounds, in every column)")
    emit()
    for kind in KINDS:
        gains = [rates[n][kind][1] / rates[n][kind][2] for n in rates]
        env_ratios = [rates[n][kind][0] / rates[n][kind][1] for n in rates]
        alone_ratios = [rates[n][kind][3] / rates[n][kind][1] for n in rates]
        emit(f"{kind:9s} new/old raw: min {min(gains):.2f}, mean {np.mean(gains):.2f} "
             f"(target >= {NEW_OVER_OLD[kind]} on every task: "
             f"{'met' if min(gains) >= NEW_OVER_OLD[kind] else 'MISSED'}); env/new raw: "
             f"min {min(env_ratios):.3f}, mean {np.mean(env_ratios):.3f}; env alone/new raw: "
             f"min {min(alone_ratios):.3f}, mean {np.mean(alone_ratios):.3f} (target >= "
             f"{ENV_OVER_RAW}: {'met' if min(alone_ratios) >= ENV_OVER_RAW else 'MISSED'})")
    mean_env = np.mean([rates[n]["random"][0] for n in rates])
    emit(f"synergy_suite mean env steps/s, random actions: {mean_env:.0f}")
    if _GYM.value:
        gym_rate, gym_raw = measure_gymnasium(_EPISODES.value, _REPEATS.value)
        emit(f"gymnasium AdroitHandRelocate-v1, random actions: env {gym_rate:.0f} steps/s, "
             f"raw {gym_raw:.0f}, env/raw {gym_rate / gym_raw:.3f}")
        emit(f"synergy_suite mean steps/s / gymnasium steps/s: {mean_env / gym_rate:.3f} "
             f"(target >= 1: {'met' if mean_env >= gym_rate else 'MISSED'})")
    if _OUT.value:
        flags_used = (f"--episodes={_EPISODES.value} --repeats={_REPEATS.value}"
                      + ("" if _GYM.value else " --nogymnasium")
                      + ("" if list(_TASKS.value) == list(tasks.ALL)
                         else f" --tasks={','.join(_TASKS.value)}"))
        rs.write_report(_OUT.value, "Throughput", "throughput.py", flags_used, lines)


if __name__ == "__main__":
    cli.run(main)
