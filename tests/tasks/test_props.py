import gc
import os

import numpy as np
import pytest
import trimesh

from synergy_suite import tasks
from synergy_suite.tasks import objects, props
from synergy_suite.tasks.environment import make as make_env
from tests.conftest import hold_action


def _torus(path):
    """A non-convex solid (the hole is not in its convex hull)."""
    mesh = trimesh.creation.torus(major_radius=0.05, minor_radius=0.015,
                                  major_sections=24, minor_sections=12)
    mesh.export(path)
    return mesh


@pytest.fixture(scope="module")
def torus_cache(tmp_path_factory):
    """One CoACD run shared by the tests below (it takes a few seconds)."""
    root = tmp_path_factory.mktemp("torus")
    path, cache = root / "torus.stl", root / "cache"
    mesh = _torus(path)
    prop = props.MeshProp.from_file(path, mass=0.25, cache_dir=cache)
    return path, cache, mesh, prop


def test_from_file_decomposes_and_composes_into_a_task(torus_cache):
    path, _, mesh, prop = torus_cache
    assert prop.decomposition_source == "coacd"
    assert len(prop.collision_parts) > 2
    assert all(p.is_convex for p in prop.collision_parts)
    # The parts approximate the solid, not its hull (which fills the hole).
    parts_volume = sum(p.volume for p in prop.collision_parts)
    assert parts_volume < 0.8 * mesh.convex_hull.volume
    np.testing.assert_allclose(prop.extents, mesh.extents, rtol=0.05)

    env = make_env(tasks.Relocate(prop=prop, config=tasks.RelocateConfig(time_limit=50)),
                   seed=0)
    env.reset()
    physics = env.physics
    body = physics.bind(tasks.relocate.mjcf.get_attachment_frame(prop.mjcf_model))
    assert body.subtreemass == pytest.approx(0.25)
    start = prop.get_pose(physics)[0].copy()
    for _ in range(50):
        timestep = env.step(hold_action(env))
    assert timestep.last()
    assert np.linalg.norm(prop.get_pose(physics)[0] - start) < 0.003  # rests on the table


def test_second_load_hits_the_cache(torus_cache, monkeypatch):
    path, cache, _, first = torus_cache
    monkeypatch.setattr(props, "_decompose", lambda *a: pytest.fail("CoACD ran again"))
    second = props.MeshProp.from_file(path, mass=0.25, cache_dir=cache)
    assert second.decomposition_source == "cache"
    assert len(second.collision_parts) == len(first.collision_parts)
    for a, b in zip(first.collision_parts, second.collision_parts):
        np.testing.assert_allclose(a.vertices, b.vertices)
    # Scale applies after the cache: same file, same cache entry.
    scaled = props.MeshProp.from_file(path, scale=2.0, mass=0.25, cache_dir=cache)
    assert scaled.decomposition_source == "cache"
    np.testing.assert_allclose(scaled.extents, 2 * first.extents, rtol=1e-6)


def test_corrupted_cache_entry_is_recomputed_and_replaced(tmp_path, torus_cache):
    path, cache, _, first = torus_cache
    fresh = tmp_path / "cache"
    fresh.mkdir()
    (entry,) = [f for f in os.listdir(cache) if f.endswith(".npz")]
    (fresh / entry).write_bytes(b"not an npz file")
    prop = props.MeshProp.from_file(path, mass=0.25, cache_dir=fresh)
    assert prop.decomposition_source == "coacd"
    assert props.MeshProp.from_file(path, mass=0.25, cache_dir=fresh).decomposition_source == "cache"
    assert not [f for f in os.listdir(fresh) if f.endswith(".tmp")]


def test_convex_mesh_needs_no_decomposition_and_density_sets_mass(tmp_path):
    path = tmp_path / "box.obj"
    trimesh.creation.box(extents=(0.04, 0.05, 0.06)).export(path)
    prop = props.MeshProp.from_file(path, density=1000.0, cache_dir=tmp_path / "c")
    assert prop.decomposition_source == "convex"
    assert prop.mass == pytest.approx(1000 * 0.04 * 0.05 * 0.06)
    assert prop.rest_height == pytest.approx(0.03)  # resting on its largest face is fine too
    assert not (tmp_path / "c").exists()


def test_ply_files_load(tmp_path):
    path = tmp_path / "ball.ply"
    trimesh.creation.icosphere(radius=0.03).export(path)
    prop = props.MeshProp.from_file(path, mass=0.1)
    assert prop.decomposition_source == "convex"
    np.testing.assert_allclose(prop.extents, 0.06, rtol=0.01)


@pytest.mark.parametrize("content, suffix, message", [
    (b"solid garbage\nthis is not an stl file", ".stl", "not a readable stl file|no triangles"),
    (b"", ".stl", "the file is empty"),
    (b"v nan 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n", ".obj",
     "non-finite"),
    (b"v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n", ".obj", "valid collision shape"),
    (b"\x00\x01garbage", ".ply", "not a readable ply file|no triangles"),
])
def test_malformed_mesh_files_raise_a_clear_error(tmp_path, content, suffix, message):
    path = tmp_path / f"bad{suffix}"
    path.write_bytes(content)
    with pytest.raises(props.MeshError, match=message) as error:
        props.MeshProp.from_file(path, cache_dir=tmp_path / "cache")
    assert str(path) in str(error.value)
    assert path.read_bytes() == content  # never touched


def test_missing_file(tmp_path):
    with pytest.raises(props.MeshError, match="cannot read the file") as error:
        props.MeshProp.from_file(tmp_path / "nope.stl")
    assert "nope.stl" in str(error.value)


def test_absurd_scale_and_bad_arguments(tmp_path):
    path = tmp_path / "mm_box.stl"
    trimesh.creation.box(extents=(40, 50, 60)).export(path)  # millimetres
    with pytest.raises(props.MeshError, match=r"60 m after scale=1.0.*scale=0.001"):
        props.MeshProp.from_file(path)
    with pytest.raises(props.MeshError, match="0.0006 m after scale=1e-05"):
        props.MeshProp.from_file(path, scale=1e-5)
    with pytest.raises(props.MeshError, match="scale must be a positive number"):
        props.MeshProp.from_file(path, scale=-0.001)
    with pytest.raises(ValueError, match="mass or density, not both"):
        props.MeshProp.from_file(path, scale=0.001, mass=1.0, density=100.0)
    with pytest.raises(props.MeshError, match="mass must be a positive number"):
        props.MeshProp.from_file(path, scale=0.001, mass=float("nan"))
    assert props.MeshProp.from_file(path, scale=0.001).extents.max() == pytest.approx(0.06)


@pytest.mark.parametrize("name, longest, low, high", [
    ("apple", "x", 0.07, 0.09), ("banana", "x", 0.17, 0.21), ("flashlight", "x", 0.2, 0.25),
    ("camera", "x", 0.10, 0.12), ("lightbulb", "z", 0.11, 0.13), ("hammer", "x", 0.28, 0.32)])
def test_paper_objects_have_real_world_sizes(name, longest, low, high):
    prop = objects.make(name)
    axis = "xyz".index(longest)
    assert low <= prop.extents[axis] <= high
    assert prop.extents[axis] == pytest.approx(prop.extents.max())
    spec = objects.SPECS[name]  # the documented size is the modelled one
    np.testing.assert_allclose(prop.extents, np.array(spec.real_size_m) * spec.scale,
                               rtol=0.08)


def test_paper_objects_mass_parts_and_graspable_width():
    for name in objects.NAMES:
        spec = objects.SPECS[name]
        env = tasks.load(f"relocate_{name}", seed=0)
        env.reset()
        prop = env.task.prop
        body = env.physics.bind(tasks.relocate.mjcf.get_attachment_frame(prop.mjcf_model))
        assert body.subtreemass == pytest.approx(spec.mass_kg), name
        assert len(prop.collision_parts) == {"apple": 1, "banana": 6, "flashlight": 2,
                                             "camera": 3, "lightbulb": 3, "hammer": 2}[name]
        # Some part is narrow enough to close thumb and fingers around (ADROIT's
        # fingers are ~10 cm long; the DAPG ball is 7 cm across). This is a geometric
        # check only: lifting each object is the grasp synthesizer's job.
        assert min(min(p.extents[:2]) for p in prop.collision_parts) <= 0.08, name
        # The centre of mass is the body origin (the reward's object position).
        np.testing.assert_allclose(body.xipos, body.xpos, atol=1e-9)


def test_unknown_object():
    with pytest.raises(ValueError, match="unknown object 'pear'.*apple"):
        objects.make("pear")


def test_resting_rotation_turns_a_tilted_box_onto_a_face():
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.02))
    tilt = trimesh.transformations.rotation_matrix(0.3, [1, 0, 0])
    prop = props.MeshProp(name="tilted", collision_parts=[box.copy().apply_transform(tilt)],
                          visual_parts=[], mass=0.1)
    np.testing.assert_allclose(prop.extents, [0.1, 0.06, 0.02], atol=1e-9)
    assert prop.rest_height == pytest.approx(0.01)


def _resting_face_by_brute_force(hull, com):
    """The most downward hull face whose plane holds com's projection inside it,
    by the definition, one face at a time (the reference for resting_rotation)."""
    best = None
    for triangle, normal in zip(hull.triangles, hull.face_normals):
        p = com - ((com - triangle[0]) @ normal) * normal
        # p inside the triangle: the three sub-triangles' normals all agree with it.
        signs = [np.cross(triangle[(k + 1) % 3] - triangle[k], p - triangle[k]) @ normal
                 for k in range(3)]
        if min(signs) >= -1e-15 and (best is None or normal[2] < best[2]):
            best = normal
    return best


@pytest.mark.parametrize("seed", range(6))
def test_resting_rotation_turns_the_resting_face_of_any_hull_down(seed):
    rng = np.random.default_rng(seed)
    cloud = rng.normal(size=(60, 3)) * [0.05, 0.03, 0.02]
    hull = trimesh.Trimesh(cloud).convex_hull
    com = hull.center_mass + rng.normal(size=3) * 0.003
    expected = _resting_face_by_brute_force(hull, com)
    rotation = props.resting_rotation([hull], com)
    np.testing.assert_allclose(rotation[:3, :3] @ expected, [0, 0, -1], atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    (dict(mass="heavy"), r"mass must be a positive number \(kg\), got 'heavy'"),
    (dict(mass=-1.0), r"mass must be a positive number \(kg\), got -1.0"),
    (dict(density=-5.0), r"density must be a positive number \(kg/m\^3\), got -5.0"),
    (dict(density="wood"), r"density must be a positive number \(kg/m\^3\), got 'wood'"),
    (dict(scale="mm"), r"scale must be a positive number .*got 'mm'"),
])
def test_bad_mass_density_and_scale_name_the_file_and_the_argument(tmp_path, kwargs, message):
    path = tmp_path / "box.stl"
    trimesh.creation.box(extents=(0.04, 0.05, 0.06)).export(path)
    with pytest.raises(props.MeshError, match=rf"box.stl: {message}"):
        props.MeshProp.from_file(path, **kwargs)


def test_density_of_a_watertight_concave_mesh_uses_its_own_volume(torus_cache):
    path, cache, mesh, _ = torus_cache
    assert mesh.is_watertight
    prop = props.MeshProp.from_file(path, density=1000.0, cache_dir=cache)
    assert prop.mass == pytest.approx(1000.0 * mesh.volume, rel=1e-6)  # STL: float32
    parts = sum(p.volume for p in prop.collision_parts)
    assert parts > 1.05 * mesh.volume  # the convex parts would have counted more
    scaled = props.MeshProp.from_file(path, scale=2.0, density=1000.0, cache_dir=cache)
    assert scaled.mass == pytest.approx(8 * prop.mass, rel=1e-6)


def test_a_prop_in_one_task_is_refused_by_a_second_with_a_clear_error():
    prop = objects.make("apple")
    tasks.Relocate(prop)  # dropped at once: the prop stays attached to its collected arena
    gc.collect()
    with pytest.raises(ValueError, match="prop 'apple' already belongs to another task; "
                                         "build a prop per task"):
        tasks.Relocate(prop)


def test_the_rest_report_says_a_stick_modelled_upright_stands_and_one_turned_lies(tmp_path):
    """The prop keeps the stable pose nearest the file's orientation, so the same stick
    stands or lies as its file does; the report shows which before anything is built."""
    stick = trimesh.creation.box(extents=(0.02, 0.02, 0.15))
    stick.export(tmp_path / "upright.stl")
    stick.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    stick.export(tmp_path / "lying.stl")
    assert props.MeshProp.from_file(tmp_path / "upright.stl").describe_rest() == (
        "rests 15.0 cm tall, 2.0 x 2.0 cm across")
    assert props.MeshProp.from_file(tmp_path / "lying.stl").describe_rest() == (
        "rests 2.0 cm tall, 15.0 x 2.0 cm across")
