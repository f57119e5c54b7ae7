"""The benchmark script runs and prints its ratios (speed is judged by running it, not here)."""

import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _run(script, *args):
    result = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", script), *args],
                            capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_throughput_benchmark_prints_both_scenes_and_both_kinds_of_episode():
    out = _run("throughput.py", "--tasks=relocate_apple", "--episodes=1", "--repeats=1")
    for kind in ("random", "scripted"):
        row = re.search(rf"relocate_apple\s+{kind}\s+(\d+)\s+(\d+)\s+([\d.]+)\s+(\d+)\s+"
                        r"([\d.]+)", out)
        assert row, out
        old_raw, new_raw, gain, env_rate, env_ratio = (float(g) for g in row.groups())
        assert min(old_raw, new_raw, env_rate) > 0
        assert abs(gain - new_raw / old_raw) < 0.01
        assert abs(env_ratio - env_rate / new_raw) < 0.002
        assert re.search(rf"{kind}\s+new/old raw: min [\d.]+, mean [\d.]+ \(target", out)
    assert re.search(r"gymnasium AdroitHandRelocate-v1, random actions: env \d+ steps/s", out)
    assert re.search(r"synergy_suite mean steps/s / gymnasium steps/s: [\d.]+", out)


def test_step_profile_splits_the_step_and_times_every_candidate(tmp_path):
    report = tmp_path / "profile.md"
    out = _run("step_profile.py", "--tasks=relocate_apple", "--episodes=1", "--repeats=1",
               f"--out={report}")
    assert report.read_text() == out  # the file is what it printed
    shares = [float(m) for m in re.findall(r"^\| [a-z:() .]+ \| ([\d.]+) % \|", out, re.M)]
    assert len(shares) >= 10 and 90 < sum(shares[:10]) <= 101  # old scene's stages
    for label in ("no noslip pass", "contacts no grasp needs excluded", "2 substeps (5 ms)",
                  "new scene as shipped (fast)"):
        assert re.search(rf"\| {re.escape(label)}[^|]* \| \d+ \| [\d.]+ \| \d+ \| [\d.]+ \|",
                         out), label


def test_fidelity_check_compares_the_scenes_on_the_same_episodes(tmp_path):
    out = _run("physics_fidelity.py", "--objects=apple", "--episodes=2", "--cones=pyramidal",
               f"--out={tmp_path}")
    row = re.search(r"\| apple \| pyramidal \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \| (yes|\*\*no\*\*) \|",
                    out)
    assert row, out
    assert (tmp_path / "README.md").read_text().strip() == out.strip()
    assert (tmp_path / "returns.png").stat().st_size > 1000
    cells = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert cells == ["apple_pyramidal_dapg_n2_s0.json", "apple_pyramidal_fast_n2_s0.json"]
    again = _run("physics_fidelity.py", "--objects=apple", "--episodes=2",
                 "--cones=pyramidal", f"--out={tmp_path}")  # resumes from the cells
    assert again == out


def test_action_decoding_benchmark_prints_a_ratio_per_action_space():
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "action_decoding.py"),
         "--steps=50", "--repeats=1"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    for space in ("joints", "synergy", "synergy_grip", "pca"):
        row = re.search(rf"\| {space} \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) % \|", result.stdout)
        assert row, result.stdout
        assert abs(float(row[3]) - 100 * float(row[1]) / float(row[2])) < 0.2


@pytest.mark.slow  # minutes of JAX compilation: `pytest -m slow tests` runs it
def test_cnf_benchmark_prints_both_objectives():
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "benchmarks", "cnf_training.py"), "--steps=2,1",
         "--batch_clouds=2", "--field_points=32"], capture_output=True, text=True,
        timeout=600, cwd=ROOT)
    assert result.returncode == 0, result.stderr
    for objective in ("flow_matching", "likelihood"):
        assert re.search(rf"\| {objective} \| [\d.]+ \| [\d.]+ \| [\d.]+ \|", result.stdout)
    assert "likelihood / flow matching step time" in result.stdout


def test_mesh_loading_benchmark_splits_the_first_load_and_times_the_second():
    out = _run("mesh_loading.py", "--faces=2000")
    for scan in ("convex ellipsoid", "ring \\(CoACD\\)"):
        row = re.search(rf"{scan}\s+(\d+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)\s+([\d.]+)", out)
        assert row, out
        faces, first, coacd, rest, second = (float(g) for g in row.groups())
        assert faces > 1000 and abs(first - coacd - rest) < 0.02 and second > 0
    assert re.search(r"ring \(CoACD\)\s+\d+\s+[\d.]+\s+([\d.]+)", out)[1] != "0.00"  # it ran
    assert re.search(r"second load: worst [\d.]+ s \(target <= 2 s: (met|MISSED)\)", out)
