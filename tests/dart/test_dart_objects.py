"""Object families: random variation, symmetry orders, meshes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controlbasis.errors import GraspError
from controlbasis_plugins.dart.objects import FAMILIES, cylinder, rectangular_prism, sample_object, triangular_prism


def _signed_volume(vertices, faces):
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize("family", FAMILIES)
def test_samples_vary_and_stay_in_range(family):
    rng = np.random.default_rng(0)
    objects = [sample_object(family, rng) for _ in range(200)]
    yaws = np.array([o.yaw for o in objects])
    assert np.ptp(np.mod(yaws, 2 * math.pi)) > 5.0
    for o in objects:
        assert o.family == family
        assert 0.05 <= o.height <= 0.07 and abs(o.pose[2, 3] - o.height / 2) < 1e-12
        assert np.all(np.abs(o.centre[:2]) <= 0.01)
        vertices, faces = o.mesh()
        across = np.ptp(vertices[:, :2] @ np.array([[1, 0], [0, 1]]), axis=0)
        extent = max(np.linalg.norm(vertices[:, None, :2] - vertices[None, :, :2], axis=2).max(), 0.0)
        assert 0.03 - 1e-9 <= extent <= 0.10 + 1e-9, (o.dimensions, across)
        # closed, outward-wound surface whose volume is the prism's
        area = math.pi * o.dimensions["radius"] ** 2 if o.polygon is None else _polygon_area(o.polygon)
        assert _signed_volume(vertices, faces) == pytest.approx(area * o.height, rel=0.01)
    sizes = [tuple(sorted(o.dimensions.values())) for o in objects]
    assert len(set(sizes)) == len(sizes)


def _polygon_area(polygon):
    x, y = polygon[:, 0], polygon[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_symmetry_orders():
    rng = np.random.default_rng(1)
    orders = {f: {sample_object(f, rng).symmetry_order for _ in range(300)} for f in FAMILIES}
    assert orders["cylinder"] == {None}
    assert orders["rectangular_prism"] == {2, 4}
    assert orders["triangular_prism"] == {1, 3}
    assert rectangular_prism(0.05, 0.05, 0.06).symmetry_order == 4
    equilateral = 0.03 * np.array([[1, 0], [-0.5, math.sqrt(3) / 2], [-0.5, -math.sqrt(3) / 2]])
    assert triangular_prism(equilateral, 0.06).symmetry_order == 3


def test_sampling_is_deterministic():
    a = [sample_object(f, np.random.default_rng(7)) for f in FAMILIES]
    b = [sample_object(f, np.random.default_rng(7)) for f in FAMILIES]
    for x, y in zip(a, b):
        assert x.dimensions == y.dimensions
        np.testing.assert_array_equal(x.pose, y.pose)


def test_triangles_have_no_slivers():
    rng = np.random.default_rng(2)
    for _ in range(300):
        poly = sample_object("triangular_prism", rng).polygon
        for i in range(3):
            u, v = poly[(i + 1) % 3] - poly[i], poly[(i + 2) % 3] - poly[i]
            angle = math.acos(u @ v / np.linalg.norm(u) / np.linalg.norm(v))
            assert angle >= math.radians(25.0) - 1e-9
        assert _polygon_area(poly) > 0  # counter-clockwise
        np.testing.assert_allclose(poly.mean(axis=0), 0.0, atol=1e-12)


def test_triangle_kinds():
    """"any" is the family's own stream; the other kinds fix the cross-section only."""
    def draw(kind, n=200):
        rng = np.random.default_rng(3)
        return [sample_object("triangular_prism", rng, triangles=kind) for _ in range(n)]

    default = [sample_object("triangular_prism", rng) for rng in [np.random.default_rng(3)] for _ in range(200)]
    assert [o.dimensions for o in draw("any")] == [o.dimensions for o in default]
    assert 0.15 < np.mean([o.symmetry_order == 3 for o in default]) < 0.35
    equilateral, irregular = draw("equilateral"), draw("irregular")
    assert {o.symmetry_order for o in equilateral} == {3} and {o.symmetry_order for o in irregular} == {1}
    for o in equilateral:
        edges = [o.dimensions[k] for k in ("side_a", "side_b", "side_c")]
        np.testing.assert_allclose(edges, edges[0], rtol=1e-12)
    # The size (height, circumradius) comes from the same draws whatever the kind.
    def circumradius(o):
        a, b, c = (o.dimensions[k] for k in ("side_a", "side_b", "side_c"))
        return a * b * c / (4.0 * abs(_polygon_area(o.polygon)))

    first = [d[0] for d in (default, equilateral, irregular)]
    assert len({o.height for o in first}) == 1
    np.testing.assert_allclose([circumradius(o) for o in first], circumradius(first[0]), rtol=1e-9)
    with pytest.raises(GraspError, match="did you mean 'equilateral'"):
        sample_object("triangular_prism", np.random.default_rng(0), triangles="equilateal")


def test_unknown_family_and_ground_truth_is_frozen(tmp_path):
    with pytest.raises(GraspError, match="did you mean 'cylinder'"):
        sample_object("cylindre", np.random.default_rng(0))
    obj = cylinder(0.02, 0.06)
    with pytest.raises(ValueError):
        obj.pose[0, 3] = 1.0
    path = obj.write_obj(tmp_path)
    assert path.read_text().startswith("v ") and path == obj.write_obj(tmp_path)


@pytest.mark.parametrize("family", FAMILIES)
def test_a_new_pose_keeps_the_shape_and_draws_a_new_yaw(family):
    from controlbasis_plugins.dart.objects import in_new_pose

    shape = sample_object(family, np.random.default_rng(3))
    posed = [in_new_pose(shape, np.random.default_rng(seed)) for seed in range(8)]
    for obj in posed:
        assert obj.dimensions == shape.dimensions and obj.symmetry_order == shape.symmetry_order
        if shape.polygon is not None:
            np.testing.assert_array_equal(obj.polygon, shape.polygon)
        assert obj.centre[2] == pytest.approx(shape.height / 2.0)
    assert len({round(obj.yaw, 9) for obj in posed}) == 8
