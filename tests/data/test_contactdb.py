import numpy as np
import pytest
import trimesh

from synergy_suite.data import contactdb


def _write_map(path, values_fn, colours=True, nan=False):
    """A 10 cm sphere whose contact value is a known function of the vertex."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    values = values_fn(mesh.vertices)
    if colours:
        red = np.round(np.clip(values, 0, 1) * 255).astype(np.uint8)
        colour = np.stack([red, red, red, np.full_like(red, 255)], axis=1)
        mesh.visual.vertex_colors = colour
    if nan:
        mesh.vertices[0] = np.nan
    mesh.export(path)
    return mesh, values


def _cap(vertices):
    """1 on the top cap (z > 3 cm), fading to a small observed value elsewhere."""
    return np.where(vertices[:, 2] > 0.03, 1.0, 0.2)


def test_samples_only_the_high_contact_region(tmp_path):
    path = tmp_path / "cap.ply"
    _write_map(path, _cap)
    points, rotation = contactdb.contact_points_from_file(path, num_points=2048)
    assert points.shape == (2048, 3)
    np.testing.assert_array_equal(rotation, np.eye(3))
    np.testing.assert_allclose(np.linalg.norm(points, axis=1), 0.05, atol=0.002)  # on surface
    assert points[:, 2].min() > 0.025  # the cap, give or take one triangle
    # Area-weighted: the cap's points are spread around the z axis, not clumped.
    assert abs(points[:, 0].mean()) < 0.003 and abs(points[:, 1].mean()) < 0.003


def test_rotation_augmentation_is_seeded_and_rigid(tmp_path):
    path = tmp_path / "cap.ply"
    _write_map(path, _cap)
    a, ra = contactdb.contact_points_from_file(path, 512, rng=np.random.default_rng(3),
                                               rotate=True)
    b, rb = contactdb.contact_points_from_file(path, 512, rng=np.random.default_rng(3),
                                               rotate=True)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(ra @ ra.T, np.eye(3), atol=1e-12)
    unrotated = a @ ra  # undo
    assert unrotated[:, 2].min() > 0.025


def test_mesh_plus_value_array_form(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    values = np.clip(mesh.vertices[:, 0] / 0.05, 0, 1)  # grows towards +x
    points, _ = contactdb.sample_contact_points(mesh, values, num_points=300, threshold=0.9)
    assert points[:, 0].min() > 0.04


def test_normalization_ignores_unobserved_zeros():
    out = contactdb.normalize_contact(np.array([0.0, 0.2, 0.6, 1.0]))
    np.testing.assert_allclose(out, [0.0, 0.0, 0.5, 1.0])


def test_bad_maps_have_clear_errors(tmp_path):
    no_colour = tmp_path / "plain.ply"
    _write_map(no_colour, _cap, colours=False)
    with pytest.raises(contactdb.ContactMapError, match="plain.ply: no per-vertex colours"):
        contactdb.contact_points_from_file(no_colour)
    zero = tmp_path / "zero.ply"
    _write_map(zero, lambda v: np.zeros(len(v)))
    with pytest.raises(contactdb.ContactMapError, match="zero.ply: the contact map is all zero"):
        contactdb.contact_points_from_file(zero)
    nan = tmp_path / "nan.ply"
    _write_map(nan, _cap, nan=True)
    with pytest.raises(contactdb.ContactMapError, match="nan.ply: the mesh has non-finite"):
        contactdb.contact_points_from_file(nan)
    mesh = trimesh.creation.icosphere(subdivisions=1)
    with pytest.raises(contactdb.ContactMapError, match="3 contact values for 42 vertices"):
        contactdb.sample_contact_points(mesh, np.ones(3))


def test_loading_alone_refuses_nan_vertices_and_all_zero_maps(tmp_path):
    nan, zero, good = tmp_path / "nan.ply", tmp_path / "zero.ply", tmp_path / "good.ply"
    _write_map(nan, _cap, nan=True)
    _write_map(zero, lambda v: np.zeros(len(v)))
    _write_map(good, _cap)
    with pytest.raises(contactdb.ContactMapError, match="nan.ply: the mesh has non-finite"):
        contactdb.load_contact_map(nan)
    with pytest.raises(contactdb.ContactMapError, match="zero.ply: the contact map is all zero"):
        contactdb.load_contact_map(zero)
    mesh, values = contactdb.load_contact_map(good)
    assert len(values) == len(mesh.vertices) and values.max() == 1.0
