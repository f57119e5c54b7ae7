"""CNF training speed on this machine: jit compile time and clouds per second,
for both objectives side by side (same encoder, field, batch and points).

    python benchmarks/cnf_training.py --out=results/cnf_benchmark.md
"""

import time

import synergy_suite  # noqa: F401
import numpy as np
from absl import app, flags

from synergy_suite import cli
from synergy_suite.models import training

_STEPS = flags.DEFINE_list("steps", ["20", "3"], "Timed steps: flow matching, likelihood.")
_BATCH = flags.DEFINE_integer("batch_clouds", 8, "Clouds per step.")
_FIELD_POINTS = flags.DEFINE_integer("field_points", 512, "Points per cloud in the objective.")
_OUT = flags.DEFINE_string("out", None, "Also write the report to this markdown file.")


def time_objective(objective: str, steps: int):
    config = training.CNFTrainConfig(objective=objective, batch_clouds=_BATCH.value,
                                     field_points=_FIELD_POINTS.value, iterations=1000)
    rng = np.random.default_rng(0)
    clouds = rng.normal(size=(64, 2048, 3)).astype(np.float32)
    state = training.init_cnf_state(config)
    step = training.make_cnf_step(config)
    start = time.perf_counter()
    state, stats = step(state, clouds[: config.batch_clouds])
    float(stats["loss"])
    compile_seconds = time.perf_counter() - start
    start = time.perf_counter()
    for i in range(steps):
        batch = clouds[rng.integers(len(clouds), size=config.batch_clouds)]
        state, stats = step(state, batch)
        float(stats["loss"])
    per_step = (time.perf_counter() - start) / steps
    return compile_seconds, per_step, config


def main(argv):
    del argv
    lines = ["CNF training step (PointNet encoder + 512x3 concat-squash field, Adam), "
             f"{_BATCH.value} clouds x {_FIELD_POINTS.value} points per step:", "",
             "| objective | compile + first step (s) | step (s) | clouds / s |",
             "|---|---|---|---|"]
    results = {}
    for objective, steps in zip(training.OBJECTIVES, _STEPS.value):
        compile_seconds, per_step, config = time_objective(objective, int(steps))
        results[objective] = per_step
        lines.append(f"| {objective} | {compile_seconds:.1f} | {per_step:.3f} | "
                     f"{config.batch_clouds / per_step:.1f} |")
        print(lines[-1], flush=True)
    lines += ["", f"likelihood / flow matching step time: "
              f"{results['likelihood'] / results['flow_matching']:.1f}x "
              f"(likelihood solves with rtol = atol = "
              f"{training.CNFTrainConfig().train_solver.rtol:g}, exact trace)."]
    report = "\n".join(lines) + "\n"
    cli.print_report(report, _OUT.value)


if __name__ == "__main__":
    cli.run(main)
