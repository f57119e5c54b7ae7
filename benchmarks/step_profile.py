"""Where mj_step's time goes on every task, and what each cheaper-step candidate buys.

States are recorded in the old scene (`physics=dapg`) along scripted
grasp-and-carry episodes and along random-action episodes
(benchmarks/recorded_states.py). On them, for each task:
1. MuJoCo's own timers split mj_step into its stages, in the old scene and in
   the new default (`fast`);
2. every candidate change is timed alone, as bare mj_step over the same states,
   against the old scene in the same run: no noslip pass; fewer solver and
   line-search iterations with a looser tolerance; contacts that no grasp
   needs excluded (arm mount against the table, the thumb base's 1 mm boxes);
   prop collision parts capped at 64 vertices; 3 and 2 substeps per control
   step; and the new scene as shipped.

    python benchmarks/step_profile.py --out=results/step_profile.md
    python benchmarks/step_profile.py --tasks=relocate_apple --episodes=1 --repeats=1
"""

import copy
import time

import numpy as np
from absl import app, flags

import recorded_states as rs
from synergy_suite import cli, fileio, tasks
from synergy_suite.tasks import environment, physics

_TASKS = flags.DEFINE_list("tasks", list(tasks.ALL), "Tasks to profile.")
_EPISODES = flags.DEFINE_integer("episodes", 2, "Recorded episodes per kind (scripted, random).")
_REPEATS = flags.DEFINE_integer("repeats", 3, "Timing rounds; the fastest is kept.")
_OUT = flags.DEFINE_string("out", None, "Also write the report to this markdown file.")

_CAP_VERTICES = 64
_THUMB_BOXES = ("V_thbase", "V_thhub")
_MOUNT_BODIES = ("forearm", "wrist")


def _farthest_points(points, count):
    """`count` of `points` chosen farthest-first: a hull that keeps the extremes."""
    chosen = [int(np.argmax(np.linalg.norm(points - points.mean(0), axis=1)))]
    distance = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(count - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return points[sorted(chosen)]


def _exclude_unneeded_contacts(task):
    hand = task.hand.mjcf_model
    for name in _MOUNT_BODIES:
        task.arena.mjcf_model.contact.add("exclude", body1="world",
                                          body2=hand.find("body", name))
    for name in _THUMB_BOXES:
        geom = hand.find("geom", name)
        geom.contype, geom.conaffinity = 0, 0


def _cap_prop_vertices(task):
    for mesh in task.prop.mjcf_model.asset.mesh:
        vertices = mesh.vertex.reshape(-1, 3) if mesh.vertex is not None else None
        if mesh.name.startswith("collision_") and len(vertices) > _CAP_VERTICES:
            mesh.vertex = _farthest_points(vertices, _CAP_VERTICES).ravel()
            mesh.face = None  # MuJoCo hulls the vertex cloud itself


def _edited_model(name, edit):
    task = tasks.build_task(name, physics="dapg")
    edit(task)
    env = environment.make(task, seed=0)
    env.reset()
    return env.physics.model.ptr


def _with_options(model, substeps=5, **options):
    changed = copy.copy(model)
    for key, value in options.items():
        setattr(changed.opt, key, value)
    changed.opt.timestep = physics.CONTROL_TIMESTEP / substeps
    return changed, substeps


def candidates(name, old_model):
    """(label, model, substeps) of every candidate, each alone, and the new scene."""
    fast_model, fast_substeps = rs.compiled_model(name)  # the default scene
    return [
        ("no noslip pass (noslip_iterations 0)", *_with_options(old_model, noslip_iterations=0)),
        ("solver: 10 iterations, 10 line-search, tolerance 1e-6",
         *_with_options(old_model, iterations=10, ls_iterations=10, tolerance=1e-6)),
        ("contacts no grasp needs excluded", _edited_model(name, _exclude_unneeded_contacts), 5),
        (f"prop parts capped at {_CAP_VERTICES} vertices", _edited_model(name, _cap_prop_vertices), 5),
        ("3 substeps (3.33 ms)", *_with_options(old_model, substeps=3)),
        ("2 substeps (5 ms)", *_with_options(old_model, substeps=2)),
        ("2 substeps, no noslip pass", *_with_options(old_model, substeps=2, noslip_iterations=0)),
        (f"new scene as shipped ({physics.DEFAULT_SCENE})", fast_model, fast_substeps),
    ]


def profile_task(name, episodes, repeats, emit):
    old_env = tasks.load(name, seed=0, physics="dapg")
    grasp = rs.record(old_env, episodes, "scripted")
    random = rs.record(old_env, episodes, "random")
    old_model = old_env.physics.model.ptr
    emit(f"\n## {name}\n")
    emit(f"Recorded: {len(grasp)} scripted grasp-and-carry control steps "
         f"({grasp.contacts:.1f} contacts per step), {len(random)} random-action steps "
         f"({random.contacts:.1f}).\n")
    fast_model, fast_substeps = rs.compiled_model(name)
    old_shares = rs.timer_shares(old_model, grasp, 5)
    new_shares = rs.timer_shares(fast_model, grasp, fast_substeps)
    emit("Where mj_step's time goes on the grasp-and-carry states (MuJoCo's timers):\n")
    emit("| stage | old scene: share | us per physics step | new scene: share | "
         "us per physics step |")
    emit("|---|---|---|---|---|")
    for (label, old_share, old_us), (_, new_share, new_us) in zip(old_shares, new_shares):
        emit(f"| {label} | {100 * old_share:.1f} % | {old_us:.1f} | "
             f"{100 * new_share:.1f} % | {new_us:.1f} |")
    emit("")
    # Interleaved rounds, fastest kept: a noisy moment then hits every candidate alike.
    timed = [("old scene (dapg)", old_model, 5)] + candidates(name, old_model)
    best = {label: [np.inf, np.inf] for label, _, _ in timed}
    for _ in range(repeats):
        for label, model, substeps in timed:
            best[label][0] = min(best[label][0], rs.replay_seconds(model, grasp, substeps))
            best[label][1] = min(best[label][1], rs.replay_seconds(model, random, substeps))
    emit("Each candidate alone, raw control steps/s on the same states (best of "
         f"{repeats} interleaved rounds), and its ratio to the old scene:\n")
    emit("| candidate | grasp-and-carry | ratio | random actions | ratio |")
    emit("|---|---|---|---|---|")
    base_grasp, base_random = best[timed[0][0]]
    ratios = {}
    for label, _, _ in timed:
        g, r = len(grasp) / best[label][0], len(random) / best[label][1]
        ratios[label] = (base_grasp / best[label][0], base_random / best[label][1])
        emit(f"| {label} | {g:.0f} | {ratios[label][0]:.2f} | {r:.0f} | "
             f"{ratios[label][1]:.2f} |")
    del ratios[timed[0][0]]
    return ratios


def main(argv):
    del argv
    lines = []

    def emit(line):
        print(line, flush=True)
        lines.append(line)

    emit("# Step profile (generated by benchmarks/step_profile.py)\n")
    flags_used = (f"--episodes={_EPISODES.value} --repeats={_REPEATS.value}"
                  + ("" if list(_TASKS.value) == list(tasks.ALL)
                     else f" --tasks={','.join(_TASKS.value)}"))
    emit(f"Command: `python benchmarks/step_profile.py {flags_used}"
         + (f" --out={_OUT.value}`  " if _OUT.value else "`  "))
    emit(f"Machine: {rs.machine()}  ")
    emit(f"Date: {time.strftime('%Y-%m-%d %H:%M %Z')}")
    all_ratios = {name: profile_task(name, _EPISODES.value, _REPEATS.value, emit)
                  for name in _TASKS.value}
    emit("\n## Summary: ratio to the old scene, worst task (grasp-and-carry / random)\n")
    emit("| candidate | worst grasp-and-carry | worst random |")
    emit("|---|---|---|")
    for label in next(iter(all_ratios.values())):
        emit(f"| {label} | {min(r[label][0] for r in all_ratios.values()):.2f} | "
             f"{min(r[label][1] for r in all_ratios.values()):.2f} |")
    if _OUT.value:
        fileio.atomic_write(_OUT.value, ("\n".join(lines) + "\n").encode())


if __name__ == "__main__":
    cli.run(main)
