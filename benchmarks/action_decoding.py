"""What decoding a synergy action costs per control step, beside the step itself.

For each action space on one task, in one run: the mean time of
`action_space.control_into` (the decoding, as a step does it: R(z) for the synergy
spaces, written into a control array) and of a whole `env.step` with random actions,
and their ratio (target: < 10 %).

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
_REPEATS = flags.DEFINE_integer("repeats", 5, "Measurements per space, interleaved "
                                 "(the best is kept).")
_OUT = flags.DEFINE_string("out", None, "Also write the report to this markdown file.")
_SYNERGY_DIR = flags.DEFINE_string("synergy_dir", None, "A synergy bundle (or a folder of "
                                   "<object>_z4 bundles) to decode; default: the shipped one.")


class Measurement:
    """One action space's environment, its random actions and its best times so far."""

    def __init__(self, space: str, steps: int):
        kwargs = {} if _SYNERGY_DIR.value is None or space == "joints" else dict(
            synergy_dir=_SYNERGY_DIR.value)
        self.env = tasks.load(_TASK.value, seed=0, action_space=space, time_limit=10 ** 6,
                              **kwargs)
        self.env.reset()
        self.actions = np.random.default_rng(0).uniform(
            -1, 1, (steps,) + self.env.action_spec().shape)
        self.decode = self.step = float("inf")

    def repeat(self):
        control_into = self.env.task.action_space.control_into
        control = self.env.physics.data.ctrl.copy()
        start = time.perf_counter()
        for a in self.actions:
            control_into(a, control)
        self.decode = min(self.decode, (time.perf_counter() - start) / len(self.actions))
        start = time.perf_counter()
        for a in self.actions:
            self.env.step(a)
        self.step = min(self.step, (time.perf_counter() - start) / len(self.actions))


def main(argv):
    del argv
    from synergy_suite import versions
    lines = [f"Action decoding vs environment step on {_TASK.value} "
             f"({_STEPS.value} random actions, best of {_REPEATS.value}; bundle: "
             f"{_SYNERGY_DIR.value or 'shipped'}); "
             f"{versions.describe()}:", "",
             "| action space | decode (us) | env step (us) | decode / step |",
             "|---|---|---|---|"]
    spaces = {space: Measurement(space, _STEPS.value) for space in action_spaces.ACTION_SPACES}
    # Interleaved, so that a slow spell of a shared machine meets every space alike.
    for i in range(_REPEATS.value):
        for m in spaces.values():
            m.repeat()
        print(f"repeat {i + 1}/{_REPEATS.value}", flush=True)
    for space, m in spaces.items():
        lines.append(f"| {space} | {1e6 * m.decode:.1f} | {1e6 * m.step:.1f} | "
                     f"{100 * m.decode / m.step:.1f} % |")
    report = "\n".join(lines) + "\n"
    cli.print_report(report, _OUT.value)


if __name__ == "__main__":
    cli.run(main)
