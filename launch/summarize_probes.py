"""One table of many scripted-plan probes: success overall and by pose, per report.

    python launch/summarize_probes.py --reports=results/plan_probes/reports \
        --order=as_chosen,close_later,hover_low,aim_forward,no_turn,turned_set_back \
        --out=results/plan_probes/summary.md

Why: a probe script writes one `launch/eval.py --report` file per (plan, variant),
named PLAN_sN_VARIANT.md; people compare them side by side. The rows are sorted by
plan, then by the variants' --order.
"""

import os
import re

from absl import app, flags

from synergy_suite import cli, fileio

_REPORTS = flags.DEFINE_string("reports", None, "Folder of eval.py --report files.",
                               required=True)
_ORDER = flags.DEFINE_list("order", None, "The variants, in the order of the rows.",
                           required=True)
_OUT = flags.DEFINE_string("out", None, "Markdown file to write (atomically).",
                           required=True)
_EPISODES = flags.DEFINE_integer("episodes", 100, "Episodes per report (for the caption).")


def summary_rows(folder: str, order):
    """(plan, variant, success %, no_lift, success by pose...) of every report."""
    rows = []
    for name in sorted(os.listdir(folder)):
        if not name.endswith(".md"):
            continue
        match = re.match(r"(\w+_s\d)_(\w+)\.md$", name)
        if not match or match.group(2) not in order:
            raise ValueError(f"{os.path.join(folder, name)}: not PLAN_sN_VARIANT.md with a "
                             f"variant of --order ({', '.join(order)})")
        with open(os.path.join(folder, name)) as f:
            tables = [t for t in f.read().split("\n\n") if t.startswith("| task")]
        outcome = tables[0].splitlines()[2].strip("| ").split(" | ")
        pose = tables[1].splitlines()[2].strip("| ").split(" | ")
        rows.append((*match.groups(), outcome[3], outcome[5], *pose[2:]))
    return sorted(rows, key=lambda r: (r[0], order.index(r[1])))


def main(argv):
    del argv
    rows = summary_rows(_REPORTS.value, _ORDER.value)
    lines = ["| plan | variant | success % | no_lift | y -0.15..0 | y 0..0.15 | y 0.15..0.3 "
             "| turn 0..30 | turn 30..60 | turn 60..90 |", "|---" * 10 + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    text = (f"Success % (episodes) of each plan and variant, {_EPISODES.value} episodes, "
            "--seed=0.\n\n" + "\n".join(lines) + "\n")
    fileio.atomic_write(_OUT.value, text.encode())
    print(text)


if __name__ == "__main__":
    cli.run(main)
