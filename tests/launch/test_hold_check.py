"""launch/hold_check.py end to end on a few apple seeds."""

import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(*args):
    return subprocess.run([sys.executable, os.path.join(ROOT, "launch", "hold_check.py"), *args],
                          capture_output=True, text=True, timeout=900, cwd=ROOT)


def test_hold_check_writes_the_table(tmp_path):
    out = tmp_path / "hold.md"
    result = _run("--objects=apple", "--attempts=6", f"--out={out}")
    assert result.returncode == 0, result.stderr
    row = re.search(r"\| apple \| 6 \| (\d+) \| (\d+) \|", out.read_text())
    assert row, out.read_text()
    kept, held = int(row.group(1)), int(row.group(2))
    assert 1 <= kept <= 6 and 0 <= held <= kept  # 40-60 % of apple attempts hold
    assert out.read_text() in result.stdout


def test_hold_check_rejects_unknown_objects(tmp_path):
    result = _run("--objects=apple,teapot", f"--out={tmp_path / 'hold.md'}")
    assert result.returncode != 0 and "unknown objects ['teapot']" in result.stderr
    assert "Traceback" not in result.stderr and not (tmp_path / "hold.md").exists()
