"""Shipped policies: a finished run exported small, scored by eval.py --pretrained."""

import dataclasses
import json
import os
import shutil
import subprocess
import sys

import pytest

from synergy_suite.agents import executors
from synergy_suite.agents.npg import builder, shipped, training
from synergy_suite.agents.npg.config import recipe_config
from synergy_suite.experts import search
from synergy_suite.models import decoder

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _finished_run(workdir):
    """A tiny residual run of the default recipe on a kept plan, finished and scored."""
    config = recipe_config("residual", task="relocate_apple", action_space="joints",
                           iterations=1, episodes_per_iteration=2, time_limit=10,
                           eval_every=1, eval_episodes=1, final_time_limit=15,
                           final_episodes=4, select_episodes=2, executor="local")
    plain = builder.make_env_factory(recipe_config("scratch", task="relocate_apple",
                                                   action_space="joints"))
    os.makedirs(workdir)
    with open(os.path.join(workdir, search.FILE_NAME), "w") as f:
        json.dump(dict(plan=search.candidate_plans(plain())[0]), f)
    factory = builder.make_env_factory(config, workdir)
    loop = training.TrainingLoop(config, workdir, factory, executors.LocalExecutor(factory),
                                 progress=False)
    loop.run()
    final = loop.final_evaluation()
    loop.close()
    return config, final


def test_an_exported_run_is_scored_by_eval_as_it_was(tmp_path):
    workdir = str(tmp_path / "run")
    with pytest.raises(ValueError, match="no shipped policy for relocate_apple in the joints"):
        shipped.path_of("relocate_apple", "joints", root=tmp_path / "shipped")
    config, final = _finished_run(workdir)
    folder = shipped.export(workdir, root=tmp_path / "shipped")
    assert shipped.available(tmp_path / "shipped") == ["relocate_apple_joints"]
    assert sorted(os.listdir(folder)) == ["check.json", "checkpoint.pkl", "final.json",
                                          "selection.json", "source.json", "start.json",
                                          "teacher.json"]
    with open(os.path.join(folder, "check.json")) as f:
        checked = json.load(f)
    assert checked["successes"] == final["successes"][:4]  # its final episodes, replayed
    with open(os.path.join(folder, "check.json"), "w") as f:  # as if made by other sums
        json.dump(dict(checked, returns=[0.0] * 4), f)
    assert shipped.recheck("relocate_apple_joints", root=tmp_path / "shipped") == checked
    with open(os.path.join(folder, "check.json")) as f:
        assert json.load(f) == checked
    with pytest.raises(ValueError, match="no shipped policy 'relocate_mug_joints'"):
        shipped.recheck("relocate_mug_joints", root=tmp_path / "shipped")
    assert os.path.getsize(os.path.join(folder, "checkpoint.pkl")) < 100_000
    state = training.load_checkpoint(os.path.join(folder, "checkpoint.pkl"))
    assert training.config_from_dict(state["config"]) == config and state["learner"] == {}
    result = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "eval.py"), "--pretrained",
         "--task=relocate_apple", "--action_space=joints", "--episodes=4"],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env=dict(os.environ, SYNERGY_SUITE_POLICIES=str(tmp_path / "shipped")))
    assert result.returncode == 0, result.stderr
    line = result.stdout.splitlines()[0]
    assert "time_limit=15" in line and "plan retries=6" in line
    assert f"success {100 * final['success_rate']:.1f} %" in line  # its final episodes
    assert f"return {final['mean_return']:.2f}" in line
    missing = subprocess.run(
        [sys.executable, os.path.join(ROOT, "launch", "eval.py"), "--pretrained",
         "--task=relocate_hammer"], cwd=ROOT, capture_output=True, text=True,
        env=dict(os.environ, SYNERGY_SUITE_POLICIES=str(tmp_path / "shipped")))
    assert missing.returncode == 2
    assert "no shipped policy for relocate_hammer in the synergy_grip space; shipped: " \
           "relocate_apple_joints" in missing.stderr


@pytest.mark.heavy
@pytest.mark.parametrize("name", shipped.available() or ["none shipped"])
def test_every_shipped_policy_replays_its_check(name):
    """Each policy in the package on the first episodes its run was scored on: the same
    success and return as when it shipped (same seeds, deterministic policy). Two of the
    recorded episodes: each is 1000 steps of plan and policy, and thirteen policies ship."""
    if name == "none shipped":
        pytest.skip("no policy ships")
    folder = os.path.join(shipped.DIR, name)
    with open(os.path.join(folder, shipped.CHECK_NAME)) as f:
        recorded = json.load(f)
    episodes = min(2, recorded["episodes"])
    replayed = shipped.check(folder, episodes)
    assert replayed["successes"] == recorded["successes"][:episodes]
    assert replayed["returns"] == pytest.approx(recorded["returns"][:episodes], rel=1e-6)


def test_a_synergy_policy_ships_only_with_the_bundle_it_was_trained_with(tmp_path):
    """A run that decoded through a bundle folder of its machine ships pointing at the
    package's bundles, if the package's is that bundle; else a clear error."""
    same = tmp_path / "same" / "apple_z4"
    shutil.copytree(decoder.default_bundle_dir("apple"), same)
    config = recipe_config("scratch", task="relocate_apple", action_space="synergy",
                           synergy_dir=str(same.parent))
    fingerprint = decoder.load_decoder(same).fingerprint
    state = {"config": dataclasses.asdict(config), training.BUNDLE_KEY: fingerprint}
    packaged = shipped.with_package_bundles(state, str(tmp_path))
    assert packaged["config"]["synergy_dir"] == "" and state["config"]["synergy_dir"]
    assert training.config_from_dict(packaged["config"]) == dataclasses.replace(
        config, synergy_dir="")
    other = dict(state, **{training.BUNDLE_KEY: "0123456789abcdef"})
    with pytest.raises(ValueError, match="which the package does not ship.*"
                                         "--export_pretrained"):
        shipped.with_package_bundles(other, str(tmp_path))
