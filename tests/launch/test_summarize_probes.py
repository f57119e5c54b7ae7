"""launch/summarize_probes.py on real launch/eval.py reports."""

import os
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(script, *args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", script), *args],
                          capture_output=True, text=True, timeout=600, cwd=ROOT)


def test_probe_reports_become_one_table_in_the_variants_order(tmp_path):
    reports = tmp_path / "reports"
    reports.mkdir()
    for variant, flags in (("low", ["--plan_override=hover=0.05"]), ("as_chosen", [])):
        result = _run("eval.py", "--task=relocate_apple", "--policy=scripted",
                      "--action_space=joints", "--episodes=2", "--time_limit=100",
                      f"--report={reports / f'apple_s0_{variant}.md'}", *flags)
        assert result.returncode == 0, result.stderr
    out = tmp_path / "summary.md"
    result = _run("summarize_probes.py", f"--reports={reports}", "--order=as_chosen,low",
                  f"--out={out}", "--episodes=2")
    assert result.returncode == 0, result.stderr
    lines = out.read_text().splitlines()
    assert lines[0] == "Success % (episodes) of each plan and variant, 2 episodes, --seed=0."
    rows = [line.split(" | ") for line in lines[4:]]
    assert [(r[0], r[1]) for r in rows] == [("| apple_s0", "as_chosen"), ("| apple_s0", "low")]
    for row, variant in zip(rows, ("as_chosen", "low")):
        outcome = (reports / f"apple_s0_{variant}.md").read_text().split("\n\n")[0]
        assert outcome.splitlines()[2].strip("| ").split(" | ")[3] == row[2]  # success %
    # A report it cannot place is refused by name, and nothing is written.
    (reports / "apple_s0_other.md").write_text("")
    out.unlink()
    result = _run("summarize_probes.py", f"--reports={reports}", "--order=as_chosen,low",
                  f"--out={out}")
    assert result.returncode != 0 and "apple_s0_other.md" in result.stderr
    assert not out.exists()
