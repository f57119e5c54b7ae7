"""Chunked, resumable grasp generation and dataset assembly, for real on the apple."""

import dataclasses
import json
import os

import numpy as np
import pytest

from synergy_suite.data import datasets, set_back, synthesis

CONFIG = synthesis.GenerationConfig(objects=("apple",), target_grasps=4, max_attempts=40,
                                    chunk_size=4, workers=0, contact_clouds=6,
                                    haptic_pairs=10, num_points=256,
                                    pilot=set_back.Pilot(attempts=3))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasps")
    stats = synthesis.generate(out, CONFIG, progress=False)
    synthesis.assemble_all(out, CONFIG, progress=False)
    return out, stats["apple"]


def test_generation_keeps_the_target_and_counts_attempts(built):
    out, stats = built
    assert stats["kept"] == 4 and stats["attempted"] >= 4
    assert stats["distinct"] == 4
    chunks = sorted((out / "grasps" / "apple").glob("chunk_*.npz"))
    assert len(chunks) * CONFIG.chunk_size >= stats["attempted"]
    assert not list((out / "grasps" / "apple").glob(".*tmp*"))  # no temp files left


def test_the_pilot_chooses_the_band_that_kept_most_and_the_chunks_use_it(built):
    out, stats = built
    chosen = set_back.read(synthesis.band_path(out, "apple"), CONFIG.pilot, CONFIG.seed,
                           CONFIG.physics, "apple")
    assert len(chosen["kept"]) == len(CONFIG.pilot.bands)
    assert chosen["band"] == set_back.choose(CONFIG.pilot, chosen["kept"])
    assert tuple(stats["set_back"]) == chosen["band"]
    # Its attempts are the recorded counts, on seeds no chunk uses.
    env, mesh = synthesis.attempt_environment("apple")
    band = CONFIG.pilot.bands[0]
    assert set_back.kept_in_band(env, mesh, band, CONFIG.pilot.seeds(0, 0)) == chosen["kept"][0]
    assert not set(CONFIG.pilot.seeds(0, 0)) & {
        synthesis.attempt_seed(CONFIG, i) for i in range(CONFIG.max_attempts)}
    assert synthesis.kept_grasps(out, "apple", CONFIG)["seeds"].size == 4


def test_attempt_outcomes_count_the_chunks_own_attempts(built):
    out, _ = built
    chunks = sorted((out / "grasps" / "apple").glob("chunk_*.npz"))
    band = synthesis.chosen_band(out, "apple", CONFIG)
    kept = sum(len(synthesis.read_chunk(p, CONFIG, "apple", band)["seeds"]) for p in chunks)
    attempts = len(chunks) * CONFIG.chunk_size
    totals = synthesis.outcomes(out, CONFIG, attempts, progress=False)
    assert set(totals) == {"apple"} and sum(totals["apple"].values()) == attempts
    assert totals["apple"]["kept"] == kept
    # Split in jobs of chunk_size or run at once: the same counts.
    assert synthesis.run_outcomes(out, "apple", 0, attempts, CONFIG) == totals["apple"]
    table = synthesis.outcome_table(out, CONFIG, totals)
    assert f"| apple | {'-'.join(f'{100 * v:g}' for v in band)} | {attempts} |" in table
    with pytest.raises(ValueError, match="at least one attempt"):
        synthesis.outcomes(out, CONFIG, 0, progress=False)
    assert sorted((out / "grasps" / "apple").glob("chunk_*.npz")) == chunks  # none written


def test_a_pilot_choice_breaks_ties_towards_the_earlier_band_and_refuses_bad_files(tmp_path):
    pilot = set_back.Pilot()
    assert pilot.bands[0] == (0.01, 0.03) and pilot.bands[-1] == (0.07, 0.09)
    assert set_back.choose(pilot, [3, 7, 7, 1, 0, 0, 0]) == pilot.bands[1]
    with pytest.raises(ValueError, match="2 counts for 7 bands"):
        set_back.choose(pilot, [1, 2])
    with pytest.raises(ValueError, match="at least one attempt"):
        set_back.Pilot(attempts=0)
    path = tmp_path / set_back.FILE_NAME
    assert set_back.read(path, pilot, 0, "fast") is None
    set_back.write(path, pilot, 0, "fast", [0, 1, 2, 3, 0, 0, 0])
    assert set_back.read(path, pilot, 0, "fast")["band"] == pilot.bands[3]
    with pytest.raises(set_back.PilotError, match="another pilot"):
        set_back.read(path, set_back.Pilot(attempts=5), 0, "fast")
    with pytest.raises(set_back.PilotError, match="another pilot"):
        set_back.read(path, pilot, 0, "fast", "banana")  # another object's choice
    path.write_text("{broken")
    with pytest.raises(set_back.PilotError, match="not a readable set-back file"):
        set_back.read(path, pilot, 0, "fast")
    assert path.read_text() == "{broken"


def test_a_bundles_recorded_band_is_read_and_a_corrupt_one_named(tmp_path):
    assert set_back.recorded_band(tmp_path) is None  # no synergy.json: nothing recorded
    meta = tmp_path / "synergy.json"
    for info, expected in (({"grasp_set_back": [0.02, 0.04]}, (0.02, 0.04)), ({}, None)):
        meta.write_text(json.dumps({"info": info}))
        assert set_back.recorded_band(tmp_path) == expected
    for text in ("{broken", json.dumps({"info": {"grasp_set_back": [0.04]}}),
                 json.dumps({"info": {"grasp_set_back": ["far", 1]}}), "[1, 2]",
                 json.dumps({"info": {"grasp_set_back": [0.05, 0.01]}})):
        meta.write_text(text)
        with pytest.raises(set_back.PilotError, match="synergy.json"):
            set_back.recorded_band(tmp_path)


def test_rerun_skips_finished_chunks(built):
    out, stats = built
    first = out / "grasps" / "apple" / "chunk_00000.npz"
    before = os.stat(first).st_mtime_ns
    again = synthesis.generate(out, CONFIG, progress=False)
    assert again["apple"] == stats
    assert os.stat(first).st_mtime_ns == before


def test_a_lost_chunk_is_regenerated_identically(built, tmp_path):
    out, _ = built
    copy = tmp_path / "copy"
    import shutil
    shutil.copytree(out / "grasps", copy / "grasps")
    (copy / "grasps" / "apple" / "chunk_00000.npz").unlink()  # as if it crashed mid-chunk
    synthesis.generate(copy, CONFIG, progress=False)
    a = synthesis.kept_grasps(out, "apple", CONFIG)
    b = synthesis.kept_grasps(copy, "apple", CONFIG)
    np.testing.assert_array_equal(a["seeds"], b["seeds"])
    np.testing.assert_array_equal(a["joint_angles"], b["joint_angles"])
    np.testing.assert_array_equal(a["contact_maps"], b["contact_maps"])


def test_corrupt_or_foreign_chunks_are_refused(built, tmp_path):
    out, _ = built
    import shutil
    shutil.copytree(out / "grasps", tmp_path / "grasps")
    other = dataclasses.replace(CONFIG, seed=1)
    with pytest.raises(synthesis.GenerationError, match="set_back.json: chosen by another pilot"):
        synthesis.generate(tmp_path, other, progress=False)
    wider = dataclasses.replace(CONFIG, chunk_size=8, max_attempts=80)
    with pytest.raises(synthesis.GenerationError, match="other settings"):
        synthesis.generate(tmp_path, wider, progress=False)
    path = tmp_path / "grasps" / "apple" / "chunk_00000.npz"
    path.write_bytes(b"not a chunk")
    with pytest.raises(synthesis.GenerationError, match="chunk_00000.npz"):
        synthesis.generate(tmp_path, CONFIG, progress=False)
    assert path.read_bytes() == b"not a chunk"  # left for the user to inspect


def test_chunks_of_an_older_format_are_refused(built, tmp_path):
    out, _ = built
    import shutil
    shutil.copytree(out / "grasps", tmp_path / "grasps")
    path = tmp_path / "grasps" / "apple" / "chunk_00000.npz"
    with np.load(path) as data:
        old = {k: data[k] for k in data.files if k != "pre_shapes"}
    old["format_version"] = np.int64(2)  # before the chunks kept the pre-shapes
    np.savez(path, **old)
    with pytest.raises(synthesis.GenerationError, match="chunk format 2, expected 3"):
        synthesis.kept_grasps(tmp_path, "apple", CONFIG)


def test_datasets_have_the_schema_sizes_and_splits(built):
    out, _ = built
    contact = datasets.load(synthesis.dataset_path(out, "contact_map", "apple"),
                            kind="contact_map", object_name="apple")
    assert contact.points.shape == (6, 256, 3)
    assert contact.is_test.sum() == 1  # round(6 * 0.1)
    haptic = datasets.load(synthesis.dataset_path(out, "haptic_map", "apple"),
                           kind="haptic_map", object_name="apple")
    assert haptic.points.shape == (10, 256, 3) and haptic.joint_angles.shape == (10, 22)
    assert len(np.unique(haptic.grasp_ids)) == 4
    test_ids = set(haptic.grasp_ids[haptic.is_test])
    assert test_ids and not test_ids & set(haptic.grasp_ids[~haptic.is_test])  # by grasp


def test_unrotated_haptic_clouds_lie_in_the_high_contact_region(built):
    out, _ = built
    haptic = datasets.load(synthesis.dataset_path(out, "haptic_map", "apple"))
    grasp_set = synthesis.kept_grasps(out, "apple", CONFIG)
    mesh = synthesis.object_mesh("apple")
    first = np.flatnonzero(np.r_[True, haptic.grasp_ids[1:] != haptic.grasp_ids[:-1]])[0]
    cloud = haptic.points[first]  # each grasp's first cloud is not rotated
    contact_map = grasp_set["contact_maps"][0].astype(float)
    nearest = np.argmin(np.linalg.norm(mesh.vertices[None] - cloud[:50, None], axis=2), axis=1)
    assert np.median(contact_map[nearest] / contact_map.max()) > 0.6
    np.testing.assert_allclose(haptic.joint_angles[first], grasp_set["joint_angles"][0])
    np.testing.assert_allclose(haptic.finger_commands[first], grasp_set["finger_commands"][0])
    np.testing.assert_allclose(haptic.pre_shapes[first], grasp_set["pre_shapes"][0])


def test_assembly_is_deterministic(built, tmp_path):
    out, _ = built
    synthesis.assemble(out, "apple", CONFIG)
    a = datasets.load(synthesis.dataset_path(out, "haptic_map", "apple"))
    b_paths = synthesis.assemble(out, "apple", CONFIG)
    b = datasets.load(b_paths["haptic_map"])
    np.testing.assert_array_equal(a.points, b.points)


def test_config_rejects_unknown_objects():
    with pytest.raises(ValueError, match="unknown objects"):
        synthesis.GenerationConfig(objects=("teapot",))


@pytest.mark.parametrize("field, value, says", [
    ("contact_clouds", 4, "contact_clouds and haptic_pairs >= 5"),
    ("haptic_pairs", 0, "contact_clouds and haptic_pairs >= 5"),
    ("num_points", 8, "num_points >= 16")])
def test_config_refuses_datasets_too_small_to_split(field, value, says):
    with pytest.raises(ValueError, match=says):
        synthesis.GenerationConfig(objects=("apple",), **{field: value})


def test_a_shape_the_pilot_cannot_grasp_stops_before_any_chunk(tmp_path, monkeypatch):
    import trimesh
    from synergy_suite.tasks import MeshObject
    monkeypatch.setenv("SYNERGY_SUITE_CACHE", str(tmp_path / "cache"))
    path = tmp_path / "table top.stl"
    trimesh.creation.box(extents=(0.3, 0.3, 0.01)).export(path)  # wider than the hand
    plate = MeshObject.describe(path)
    config = dataclasses.replace(CONFIG, objects=(plate,), pilot=set_back.Pilot(attempts=1))
    out = tmp_path / "data"
    with pytest.raises(synthesis.GenerationError, match="kept none of its 7 attempts"):
        synthesis.generate(out, config, progress=False)
    assert not list((out / "grasps" / plate.label).glob("chunk_*.npz"))
    with pytest.raises(synthesis.GenerationError, match="table_top"):  # again, at once
        synthesis.generate(out, config, progress=False)
