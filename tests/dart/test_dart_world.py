"""The grasp world: contact geometry, guarded moves, outcomes, determinism."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from controlbasis.errors import EffectorError
from controlbasis_plugins.dart.objects import FAMILIES, cylinder, rectangular_prism, sample_object, triangular_prism
from controlbasis_plugins.dart.world import GraspWorld, ProbeOutcome

ROBOT = Path(__file__).resolve().parents[2] / "robots" / "salisbury"
SUBSETS = (("T", "1"), ("T", "2"), ("1", "2"), ("T", "1", "2"))


@pytest.fixture(scope="module")
def exact() -> GraspWorld:
    return GraspWorld(ROBOT, position_noise=0.0, normal_noise=0.0, rng=np.random.default_rng(0))


@pytest.fixture(scope="module")
def noisy() -> GraspWorld:
    return GraspWorld(ROBOT, rng=np.random.default_rng(1))


def _hand_normal_to_world(world, n):
    return world.hand.rotation @ n


def test_box_face_normal_and_tangent_probe(exact, noisy):
    box = rectangular_prism(0.06, 0.04, 0.06)
    for world, tolerance in ((exact, 1e-6), (noisy, 0.1)):
        world.reset(box, 0.0)  # hand x = world x: the thumb closes from -x onto the face x = -0.03
        result = world.place("T")["T"]
        assert result.outcome is ProbeOutcome.CONTACT and world.engaged == ("T",)
        n = _hand_normal_to_world(world, result.reading.normal)
        assert math.acos(min(1.0, n @ [1.0, 0.0, 0.0])) < tolerance
        p = world.hand.to_world(result.reading.position)
        assert abs(p[0] + 0.03) < (1e-6 if world is exact else 0.003)
    exact.reset(box, 0.0)
    before = exact.place("T")["T"].reading
    moved = exact.probe("T", [0.004, 0.01, 0.0])  # hand frame; the x (normal) part is removed
    assert moved.outcome is ProbeOutcome.CONTACT
    np.testing.assert_allclose(moved.reading.position - before.position, [0.0, 0.01, 0.0], atol=3e-5)
    np.testing.assert_allclose(moved.reading.normal, before.normal, atol=1e-9)
    assert exact.probes == 1
    point, normal = exact.contacts_world()["T"]
    np.testing.assert_allclose(normal, [1.0, 0.0, 0.0], atol=1e-9)
    assert point[0] == pytest.approx(-0.03, abs=1e-9)


def test_cylinder_normals_are_radial(exact):
    rng = np.random.default_rng(5)
    obj = cylinder(0.03, 0.06, xy=(0.004, -0.006))
    checked = 0
    for theta in np.linspace(0.0, 2 * math.pi, 6, endpoint=False):
        exact.reset(obj, theta)
        exact.place(("T", "1", "2"))
        for _ in range(10):
            for f in exact.engaged:
                exact.probe(f, rng.uniform(-0.01, 0.01, 3))
            for f, (p, n) in exact.contacts_world().items():
                if abs(p[2] - obj.centre[2]) > obj.height / 2 - 1e-4:
                    continue  # on the rim of a cap: the normal is not radial there
                radial = np.array([obj.centre[0] - p[0], obj.centre[1] - p[1], 0.0])
                assert np.linalg.norm(radial) == pytest.approx(0.03, abs=2e-5)
                np.testing.assert_allclose(n, radial / np.linalg.norm(radial), atol=2e-3)
                reading = exact.read(f)
                np.testing.assert_allclose(exact.hand.rotation @ reading.normal, n, atol=1e-12)
                checked += 1
    assert checked > 100


def test_each_triangle_face_gives_its_normal(exact):
    corners = np.array([[0.0, 0.0], [0.07, 0.0], [0.015, 0.05]])
    obj = triangular_prism(corners, 0.06, yaw=0.4, xy=(0.003, 0.002))
    poly = obj.polygon @ obj.pose[:2, :2].T + obj.pose[:2, 3]
    edges = np.roll(poly, -1, axis=0) - poly
    inward = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]  # CCW: left is inside
    touched = set()
    for theta in np.linspace(0.0, 2 * math.pi, 12, endpoint=False):
        exact.reset(obj, theta)
        for f, r in exact.place(("T", "1", "2")).items():
            if r.outcome is not ProbeOutcome.CONTACT:
                continue
            p, n = exact.contacts_world()[f]
            tip = exact.hand.to_world(exact.fingertip(f))
            assert np.linalg.norm(p - tip) == pytest.approx(exact.tip_radius, abs=3e-5)  # mesh nearest point
            offsets = [(p[:2] - poly[i]) @ inward[i] for i in range(3)]
            face = int(np.argmin(np.abs(offsets)))
            assert abs(offsets[face]) < 1e-6  # on the surface
            if np.all(np.array(offsets) > -1e-6) and min(np.linalg.norm(p[:2] - c) for c in poly) > 1e-3:
                np.testing.assert_allclose(n[:2], inward[face], atol=1e-4)
                assert abs(n[2]) < 1e-6
                touched.add(face)
    assert touched == {0, 1, 2}


def test_mesh_files_do_not_outlive_their_load(tmp_path, monkeypatch):
    """A prism's mesh goes through files only while DART parses it: worker processes exit
    without finalizers, and a folder kept for the world's lifetime was left behind by each."""
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    world = GraspWorld(ROBOT, position_noise=0.0, normal_noise=0.0, rng=np.random.default_rng(0))
    obj = triangular_prism(np.array([[0.0, 0.0], [0.06, 0.0], [0.02, 0.05]]), 0.06)
    world.reset(obj, 0.0)
    assert world.place(("T", "1"))["T"].outcome is ProbeOutcome.CONTACT
    world.reset(obj, 1.0)  # the second load comes from the cache of shapes
    assert list(tmp_path.iterdir()) == []


def test_unreachable_targets_leave_the_finger_where_it_was(exact):
    exact.reset(rectangular_prism(0.05, 0.05, 0.06), 0.0)
    placed = exact.place("1")["1"]
    assert placed.outcome is ProbeOutcome.CONTACT
    q = exact.joint_positions("1")
    far = exact.probe("1", [0.3, 0.0, 0.0])
    assert far.outcome is ProbeOutcome.UNREACHABLE and far.reason
    np.testing.assert_array_equal(exact.joint_positions("1"), q)
    assert far.reading is placed.reading and exact.read("1") is placed.reading
    off_edge = exact.probe("1", [-0.0, 0.0, 0.05])  # 5 cm down a 6 cm box: below the table
    assert off_edge.outcome is ProbeOutcome.UNREACHABLE and off_edge.reason
    assert exact.probes == 2 and exact.engaged == ("1",)


def test_probe_around_a_corner_is_blocked_or_misses(exact):
    exact.reset(rectangular_prism(0.04, 0.04, 0.06), 0.0)
    exact.place("T")
    result = exact.probe("T", [0.0, 0.035, 0.0])  # past the edge of a 4 cm face
    assert result.outcome is ProbeOutcome.UNREACHABLE
    assert "no surface" in result.reason or "blocked" in result.reason or "links" in result.reason


def test_no_contact_when_the_approach_misses(exact):
    exact.reset(cylinder(0.015, 0.06), 0.0, wrist_position=np.array([0.0, 0.05, 0.09]))
    result = exact.place("T")["T"]
    assert result.outcome is ProbeOutcome.NO_CONTACT and "no surface" in result.reason
    assert not exact.read("T").in_contact and exact.read("T").position is None
    assert exact.engaged == ()


def test_release_and_errors(exact):
    exact.reset(cylinder(0.03, 0.06), 0.0)
    exact.place(("T", "2"))
    assert exact.engaged == ("T", "2")
    exact.release("T")
    assert exact.engaged == ("2",) and not exact.read("T").in_contact
    with pytest.raises(EffectorError, match="not in contact"):
        exact.probe("T", [0.0, 0.01, 0.0])
    with pytest.raises(EffectorError, match="did you mean"):
        exact.probe("T2", [0.0, 0.01, 0.0])
    with pytest.raises(EffectorError):
        exact.probe("2", [np.nan, 0.0, 0.0])
    with pytest.raises(EffectorError, match="preshape"):
        exact.reset(cylinder(0.03, 0.06), 0.0, preshape="fist")
    with pytest.raises(EffectorError, match="clear the palm"):
        exact.reset(cylinder(0.03, 0.2), 0.0)


def _run(seed: int):
    world = GraspWorld(ROBOT, rng=np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 100)
    log = []
    for family in FAMILIES:
        world.reset(sample_object(family, rng), rng.uniform(0, 2 * math.pi))
        world.place(world.fingers)
        for _ in range(15):
            if not world.engaged:
                break
            r = world.probe(world.engaged[int(rng.integers(len(world.engaged)))], rng.uniform(-0.01, 0.01, 3))
            log.append((r.finger, r.outcome, r.reason, None if r.reading.position is None else r.reading.position.tolist()))
    return log


def test_determinism_for_one_seed():
    assert _run(3) == _run(3)
    assert _run(3) != _run(4)


@pytest.mark.parametrize(
    "obj",
    [
        cylinder(0.015, 0.06),
        cylinder(0.05, 0.07),
        rectangular_prism(0.03, 0.03, 0.05),
        rectangular_prism(0.08, 0.06, 0.07),
        triangular_prism([[0.0, 0.0], [0.035, 0.0], [0.0175, 0.0303]], 0.06),
        triangular_prism([[0.0, 0.0], [0.09, 0.0], [0.03, 0.045]], 0.07),
    ],
    ids=["small-cyl", "large-cyl", "small-box", "large-box", "small-tri", "large-tri"],
)
def test_every_subset_can_grasp_at_some_orientation(exact, obj):
    for subset in SUBSETS:
        found = False
        for preshape in exact.preshapes:
            for theta in np.linspace(0.0, 2 * math.pi, 12, endpoint=False):
                exact.reset(obj, theta, preshape)
                results = exact.place(subset)
                if all(r.outcome is ProbeOutcome.CONTACT for r in results.values()):
                    normals = [n for _, n in exact.contacts_world().values()]
                    if len(subset) == 3 or normals[0] @ normals[1] < -0.7:  # pairs: roughly opposed
                        found = True
                        break
            if found:
                break
        assert found, f"{subset} cannot grasp {obj.family} {obj.dimensions}"


def test_render_uses_the_camera(exact):
    from controlbasis_plugins.dart import camera as camera_module  # part of the package: no skip if it breaks
    exact.reset(rectangular_prism(0.06, 0.04, 0.06), 0.3)
    image = exact.render(camera_module.Camera())
    assert image.ndim == 2 and np.isfinite(image).all() and image.max() > image.min()


def _signed_distance(obj, centre, radius):
    """A brute-force signed distance of the sphere at *centre* to the solid prism: sampled
    points of the cross-section's boundary, and the inside test by the edges' cross products."""
    local = obj.pose[:3, :3].T @ (centre - obj.pose[:3, 3])
    polygon, half = np.asarray(obj.polygon), obj.height / 2
    corners = np.roll(polygon, -1, axis=0)
    inside = all((b - a)[0] * (local[1] - a[1]) - (b - a)[1] * (local[0] - a[0]) > 0 for a, b in zip(polygon, corners))
    boundary = np.concatenate([a + np.linspace(0, 1, 2001)[:, None] * (b - a) for a, b in zip(polygon, corners)])
    to_boundary = np.min(np.linalg.norm(boundary - local[:2], axis=1))
    dz = abs(local[2]) - half
    if inside and dz <= 0:
        return -min(to_boundary, -dz) - radius
    return math.hypot(0.0 if inside else to_boundary, max(dz, 0.0)) - radius


def test_a_fingertip_inside_or_overlapping_a_prism_mesh_is_penetrating(exact):
    """FCL reports a sphere overlapping or inside the (hollow) prism mesh at a positive
    distance; the world must not take that for clearance, or a contact."""
    rng = np.random.default_rng(7)
    penetrating = 0
    for _ in range(20):
        obj = sample_object("triangular_prism", rng)
        exact.reset(obj, float(rng.uniform(-3, 3)))
        for _ in range(30):
            centre = obj.centre + np.r_[rng.uniform(-0.08, 0.08, 2), rng.uniform(-0.045, 0.045)]
            expected = _signed_distance(obj, centre, exact.tip_radius)
            assert exact._prism_penetration(centre) == pytest.approx(expected, abs=2e-5)
            distance, _ = exact._nearest(centre)
            if expected < -1e-5:
                penetrating += 1
                assert distance <= 0.0  # touching or penetrating
            elif expected > 1e-5:
                assert distance > 0.0
    assert penetrating > 30
