"""The scripted relocation through every action space: what each allows before learning.

    python launch/scripted_reference.py --out=results/scripted_reference --episodes=50

Runs `experts.plans` (the scripted plan) on every (object, action space) and writes
`table.md` (success % and mean return) and `success.png` (grouped bars).
"""

import os

import synergy_suite  # noqa: F401  first: picks MUJOCO_GL before dm_control loads
import numpy as np
from absl import app, flags
from tqdm import tqdm

from synergy_suite import cli, evaluation, fileio, tasks
from synergy_suite.experts import plans
from synergy_suite.tasks import action_spaces, objects

_OUT = flags.DEFINE_string("out", "results/scripted_reference", "Output folder.")
_OBJECTS = flags.DEFINE_list("objects", list(objects.NAMES), "Objects.")
_SPACES = flags.DEFINE_list("action_spaces", ["joints", "synergy_grip", "synergy", "pca"],
                            "Action spaces.")
_EPISODES = flags.DEFINE_integer("episodes", 50, "Episodes per (object, action space).")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of each environment.")


def table(results, names, spaces, episodes) -> str:
    lines = [f"Scripted relocation, success % (mean return), {episodes} episodes each.", "",
             "| object | " + " | ".join(spaces) + " |", "|---" * (len(spaces) + 1) + "|"]
    for name in names:
        lines.append(f"| {name} | " + " | ".join(
            f"{100 * results[name, s].success_rate:.0f} ({results[name, s].mean_return:.1f})"
            for s in spaces) + " |")
    lines.append("| **mean** | " + " | ".join(
        f"**{100 * np.mean([results[n, s].success_rate for n in names]):.1f}**"
        for s in spaces) + " |")
    return "\n".join(lines) + "\n"


def bar_chart(results, names, spaces, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4))
    width = 0.8 / len(spaces)
    x = np.arange(len(names))
    for i, space in enumerate(spaces):
        ax.bar(x + (i - (len(spaces) - 1) / 2) * width,
               [100 * results[n, space].success_rate for n in names], width, label=space)
    ax.set(xticks=x, xticklabels=names, ylabel="success %", ylim=(0, 100),
           title="Scripted relocation (hover, descend, close, carry) through each action space")
    ax.grid(axis="y", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fileio.save_figure(fig, path, dpi=100)


def main(argv):
    del argv
    try:
        objects.check_names(_OBJECTS.value)
        for space in _SPACES.value:
            action_spaces.check_name(space)
    except ValueError as e:
        raise app.UsageError(str(e)) from e
    if _EPISODES.value < 1:
        raise app.UsageError(f"--episodes must be at least 1, got {_EPISODES.value}")
    names, spaces = list(_OBJECTS.value), list(_SPACES.value)
    results = {}
    for name, space in tqdm([(n, s) for n in names for s in spaces], desc="scripted",
                            unit="run"):
        env = tasks.load(f"relocate_{name}", seed=_SEED.value, action_space=space)
        results[name, space] = evaluation.evaluate(
            env, plans.ScriptedRelocatePolicy(env), _EPISODES.value, progress=False)
        print(f"{name:<11} {space:<16} {results[name, space].summary()}", flush=True)
    os.makedirs(_OUT.value, exist_ok=True)
    fileio.atomic_write(os.path.join(_OUT.value, "table.md"),
                        table(results, names, spaces, _EPISODES.value).encode())
    bar_chart(results, names, spaces, os.path.join(_OUT.value, "success.png"))
    print(f"wrote {_OUT.value}/table.md and success.png")


if __name__ == "__main__":
    cli.run(main)
