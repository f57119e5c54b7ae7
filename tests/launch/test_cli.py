"""Bad command lines end in one readable line, never a traceback or a page of help."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(script, *args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", script), *args],
                          capture_output=True, text=True, timeout=300, cwd=ROOT)


@pytest.mark.parametrize("script, args, says", [
    ("train.py", ["--task=relocate_mug"], "unknown task 'relocate_mug'; known tasks: "),
    ("train.py", ["--iterations=-5"], "iterations must be at least 1, got -5"),
    ("train.py", ["--iterations=abc"], "flag --iterations=abc: invalid literal"),
    ("train.py", ["--num_actors=0"], "num_actors must be at least 1, got 0"),
    ("train.py", ["--physics=slow"], "flag --physics=slow: value should be one of <dapg|fast>"),
    ("eval.py", ["--checkpoint=/no/such/run"], "--checkpoint/--teacher_of: /no/such/run "
                                                "does not exist"),
    ("eval.py", ["--episodes=0"], "flag --episodes=0: 0 is not a positive integer"),
    ("build_datasets.py", ["--num_points=0"], "flag --num_points=0: 0 is not integer >= 16"),
    ("build_datasets.py", ["--pilot_only", "--outcomes=5"], "--pilot_only and --outcomes"),
    ("build_datasets.py", ["--outcomes=-1"], "flag --outcomes=-1: -1 is not"),
    ("experiment.py", ["--objects=mug"], "unknown objects ['mug']"),
])
def test_a_bad_flag_prints_one_line_naming_it_and_exits_2(script, args, says):
    result = _run(script, *args)
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"{script}: error: ") and lines[0].endswith("(see --help)")
    assert says in lines[0]


def test_jax_s_missing_tpu_line_is_not_printed():
    result = subprocess.run(
        [sys.executable, "-c", "import synergy_suite\nfrom absl import app\n"
         "def main(argv):\n    import jax; jax.numpy.zeros(1)\napp.run(main)"],
        capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    assert "Unable to initialize backend" not in result.stderr
