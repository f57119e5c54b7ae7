"""The benchmark script runs and prints its ratios (speed is judged by running it, not here)."""

import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_throughput_benchmark_prints_ratios():
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "throughput.py"),
         "--tasks=relocate_apple", "--episodes=1", "--repeats=1"],
        capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    row = re.search(r"relocate_apple\s+(\d+)\s+(\d+)\s+([\d.]+)", result.stdout)
    assert row, result.stdout
    env_rate, raw_rate, ratio = int(row[1]), int(row[2]), float(row[3])
    assert env_rate > 0 and raw_rate > 0
    assert abs(ratio - env_rate / raw_rate) < 0.01
    assert re.search(r"gymnasium Relocate-v1\s+\d+\s+\d+\s+[\d.]+", result.stdout)


def test_action_decoding_benchmark_prints_a_ratio_per_action_space():
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "action_decoding.py"),
         "--steps=50", "--repeats=1"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    for space in ("joints", "synergy", "synergy_closure", "pca"):
        row = re.search(rf"\| {space} \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) % \|", result.stdout)
        assert row, result.stdout
        assert abs(float(row[3]) - 100 * float(row[1]) / float(row[2])) < 0.2


def test_cnf_benchmark_prints_both_objectives():
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "cnf_training.py"), "--steps=2,1",
         "--batch_clouds=2", "--field_points=32"], capture_output=True, text=True,
        timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    for objective in ("flow_matching", "likelihood"):
        assert re.search(rf"\| {objective} \| [\d.]+ \| [\d.]+ \| [\d.]+ \|", result.stdout)
    assert "likelihood / flow matching step time" in result.stdout
