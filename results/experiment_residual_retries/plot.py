"""Draws probes.png from the reports in probes/: per object, the plan alone with
re-grasps, the residual policy on it (mean over seeds, each seed a dot) and the paper.

    python results/experiment_residual_retries/plot.py
    python results/experiment_residual_retries/plot.py \
        --replace=results/experiment_slow_close/probes --out=results/experiment_slow_close/probes.png
    python results/experiment_residual_retries/plot.py --replace=results/experiment_slow_close/probes \
        --replace=results/experiment_hammer_geometry/probes --out=results/experiment_hammer_geometry/probes.png
    python results/experiment_residual_retries/plot.py --seeds=0 \
        --joints=results/experiment_residual_joints/probes --out=results/experiment_residual_joints/probes.png

--replace: a folder of reports whose objects' lines replace those of probes/ (the objects
it has no report of keep theirs); repeatable, later folders replacing earlier ones. --joints: a folder of joint-space residual reports; the
synergy lines are then those of the joint-space reports' seeds only, and the figure sets
both spaces beside the paper's synergy and joint-space figures. --seeds: only these
seeds' reports (comma-separated; default: every seed of --joints, or all).
"""

import argparse
import collections
import os
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from synergy_suite import fileio  # noqa: E402
from synergy_suite.agents import experiment  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
OBJECTS = ("apple", "banana", "flashlight", "camera", "lightbulb", "hammer")


def report_seed(name):
    """The seed of a report named EXPERIMENT_OBJECT_SPACE_seedN.md."""
    found = re.search(r"_seed(\d+)\.md$", name)
    if found is None:
        raise ValueError(f"report {name!r} is not named ..._seedN.md")
    return int(found.group(1))


def success_rates(folder, seeds=None):
    """{object: {"policy": [% per seed], "teacher": [...]}} from eval.py --report files
    (of `seeds` only, if given)."""
    rates = collections.defaultdict(lambda: collections.defaultdict(list))
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".md"):
            continue
        if seeds is not None and report_seed(name) not in seeds:
            continue
        with open(os.path.join(folder, name)) as f:
            rows = f.read().split("\n\n")[0].splitlines()[2:]
        for row in rows:
            cells = [c.strip() for c in row.strip("| ").split(" | ")]
            task, line, success = cells[0], cells[1], float(cells[3])
            kind = re.match(r"(policy|teacher)=", line).group(1)
            rates[task.removeprefix("relocate_")][kind].append(success)
    return rates


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replace", action="append", default=[])
    parser.add_argument("--out", default=os.path.join(HERE, "probes.png"))
    parser.add_argument("--joints", default=None)
    parser.add_argument("--seeds", default=None, type=lambda t: {int(v) for v in t.split(",")})
    parser.add_argument("--title", default="Residual policies on re-grasping plans")
    args = parser.parse_args()
    seeds = args.seeds
    if args.joints and seeds is None:
        seeds = {report_seed(n) for n in os.listdir(args.joints) if n.endswith(".md")}
    rates = success_rates(os.path.join(HERE, "probes"), seeds)
    for folder in args.replace:
        rates.update(success_rates(folder, seeds))
    if args.joints:
        joint_rates = success_rates(args.joints, seeds)
        missing = [o for o in OBJECTS if not joint_rates[o]["policy"] or not rates[o]["policy"]]
        if missing:
            parser.error(f"no report of {', '.join(missing)} in both spaces")
        versus_figure(rates, joint_rates, args.out, sorted(seeds))
        return
    x = np.arange(len(OBJECTS))
    fig, ax = plt.subplots(figsize=(9, 4))
    bars = (("teacher", "plan alone, 6 re-grasps", "tab:gray", -0.27),
            ("policy", "residual policy on it", "tab:blue", 0.0))
    for kind, label, colour, shift in bars:
        values = [rates[o][kind] for o in OBJECTS]
        ax.bar(x + shift, [np.mean(v) for v in values], 0.27, color=colour, label=label)
        for i, v in enumerate(values):
            ax.plot(np.full(len(v), x[i] + shift), v, "k.", ms=4)
    paper = [experiment.PAPER_TABLE2[o]["synergy"][0] for o in OBJECTS]
    ax.bar(x + 0.27, paper, 0.27, color="tab:orange", label="synergy (paper)")
    means = [np.mean([np.mean(rates[o]["policy"]) for o in OBJECTS]),
             np.mean(paper)]
    ax.set_xticks(x, OBJECTS)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success % (100 episodes, 1000 steps)")
    ax.set_title(f"{args.title}: {means[0]:.1f} % mean of object "
                 f"means (paper {means[1]:.2f} %); dots: seeds")
    ax.legend(loc="lower left", fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    save(fig, args.out)


def save(fig, out):
    """Writes `fig` to `out` atomically (a crash leaves the old PNG) and closes it."""
    fig.tight_layout()
    with fileio.atomic_output(out) as path:
        fig.savefig(path, format="png", dpi=100)
    plt.close(fig)
    print("wrote", out)


def versus_figure(synergy, joints, out, seeds):
    """Per object: each space's residual policy (bar) and plan alone (tick), beside the
    paper's synergy and joint-space figures."""
    x = np.arange(len(OBJECTS))
    fig, ax = plt.subplots(figsize=(10, 5))
    width = 0.2
    ours = (("synergy", synergy, "tab:blue", -1.5 * width),
            ("joints", joints, "tab:green", -0.5 * width))
    for space, rates, colour, shift in ours:
        policy = [np.mean(rates[o]["policy"]) for o in OBJECTS]
        plan = [np.mean(rates[o]["teacher"]) for o in OBJECTS]
        ax.bar(x + shift, policy, width, color=colour,
               label=f"{space}: residual policy ({np.mean(policy):.1f} %)")
        ax.plot(x + shift, plan, "k_", ms=12, mew=2,
                label="its plan alone" if space == "synergy" else None)
    for space, colour, shift in (("synergy", "tab:orange", 0.5 * width),
                                 ("joints", "tab:red", 1.5 * width)):
        paper = [experiment.PAPER_TABLE2[o][space][0] for o in OBJECTS]
        ax.bar(x + shift, paper, width, color=colour,
               label=f"{space} (paper, {np.mean(paper):.1f} %)")
    ax.set_xticks(x, OBJECTS)
    ax.set_ylim(0, 105)
    ax.set_ylabel("success % (100 episodes, 1000 steps)")
    ax.set_title(f"Synergy and joint-space residual policies on re-grasping plans, "
                 f"seed {', '.join(map(str, seeds))}")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    save(fig, out)


if __name__ == "__main__":
    main()
