"""What decoding a synergy action costs per control step, beside the step itself.

For each action space on one task, in one run: the mean time of
`action_space.to_control` (the decoding: R(z) for the synergy spaces) and of a
whole `env.step` with random actions, and their ratio (target: < 10 %).

    python benchmarks/action_decoding.py --out=results/action_decoding.md
    python benchmarks/action_decoding.py --synergy_dir=out/synergy/apple/z4/bundle
"""

import time

import synergy_suite  # noqa: F401  picks MUJOCO_GL before dm_control loads
import numpy as np
from absl import app, flags

from synergy_suite import cli, tasks
from synergy_suite.tasks import action_spaces

_TASK = flags.DEFINE_string("task", "relocate_apple", "Task.")
_STEPS = flags.DEFINE_integer("steps", 2000, "Control steps per measurement.")
_REPEATS = flags.DEFINE_integer("repeats", 3, "Measurements per space (best is kept).")
_OUT = flags.DEFINE_string("out", None, "Also write the report to this markdown file.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", None, "A synergy bundle (or a folder of "
                                   "<object>_z4 bundles) to decode; default: the shipped one.")


def measure(space: str, steps: int, repeats: int):
    kwargs = {} if _SYNERGY_DIR.value is None or space == "joints" else dict(
        synergy_dir=_SYNERGY_DIR.value)
    env = tasks.load(_TASK.value, seed=0, action_space=space, time_limit=10 ** 6, **kwargs)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps,) + env.action_spec().shape)
    decode, step = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        for a in actions:
            env.task.action_space.to_control(a)
        decode.append((time.perf_counter() - start) / steps)
        start = time.perf_counter()
        for a in actions:
            env.step(a)
        step.append((time.perf_counter() - start) / steps)
    return min(decode), min(step)


def main(argv):
    del argv
    from synergy_suite import versions
    lines = [f"Action decoding vs environment step on {_TASK.value} "
             f"({_STEPS.value} random actions, best of {_REPEATS.value}; bundle: "
             f"{_SYNERGY_DIR.value or 'shipped'}); "
             f"{versions.describe()}:", "",
             "| action space | decode (us) | env step (us) | decode / step |",
             "|---|---|---|---|"]
    for space in action_spaces.ACTION_SPACES:
        decode, step = measure(space, _STEPS.value, _REPEATS.value)
        lines.append(f"| {space} | {1e6 * decode:.1f} | {1e6 * step:.1f} | "
                     f"{100 * decode / step:.1f} % |")
        print(lines[-1], flush=True)
    report = "\n".join(lines) + "\n"
    cli.print_report(report, _OUT.value)


if __name__ == "__main__":
    cli.run(main)
