"""The grasp controller pi_c: its local model's gradient, and descent in the DART world."""

import math

import numpy as np
import pytest

from controlbasis_plugins.grasp.controller import ControllerParams, GraspController, Status
from controlbasis_plugins.grasp.wrench import squared_residual


def circle_contacts(angles, radius, height=0.0):
    """Contacts on a circle about the origin: inward normals point at the centre."""
    angles = np.asarray(angles, float)
    points = np.stack([radius * np.cos(angles), radius * np.sin(angles), np.full_like(angles, height)], axis=1)
    return points, -points / np.linalg.norm(points, axis=1, keepdims=True)


@pytest.mark.parametrize("angles", [(0.0, 2.5), (0.3, 2.0, 4.0), (1.0, 1.4, 4.4)])
def test_descent_direction_is_the_true_derivative_on_a_curved_surface(angles):
    radius = 0.04
    controller = GraspController(tuple("ABC"[: len(angles)]), ControllerParams(prior_curvature=1 / radius))
    controller.begin()
    points, normals = circle_contacts(angles, radius)
    gradient = controller.residual_gradient(points, normals)
    h = 1e-6
    for i in range(len(angles)):
        tangent = np.array([-math.sin(angles[i]), math.cos(angles[i]), 0.0])
        moved = list(angles)
        moved[i] += h / radius  # an arc of length h along the tangent
        finite = (squared_residual(*circle_contacts(moved, radius)) - squared_residual(points, normals)) / h
        assert gradient[i] @ tangent == pytest.approx(finite, rel=1e-3, abs=1e-6)
        assert abs(gradient[i] @ normals[i]) < 1e-12  # a tangent-plane move


def test_flat_model_is_blind_to_curvature():
    points, normals = circle_contacts((0.0, 2.5), 0.04)
    flat = GraspController(("A", "B"), ControllerParams(prior_curvature=0.0))
    flat.begin()
    curved = GraspController(("A", "B"), ControllerParams(prior_curvature=25.0))
    curved.begin()
    # Two contacts on a circle: eps is all force imbalance, which only the normal's turn changes.
    assert np.linalg.norm(flat.residual_gradient(points, normals)) < 1e-9
    assert np.linalg.norm(curved.residual_gradient(points, normals)) > 1.0


@pytest.fixture(scope="module")
def world():
    from controlbasis_plugins.dart.world import GraspWorld

    return GraspWorld("salisbury", rng=np.random.default_rng(0))


@pytest.mark.parametrize("family", ["cylinder", "rectangular_prism", "triangular_prism"])
@pytest.mark.parametrize("labels", [("T", "1"), ("T", "1", "2")])
def test_controllers_descend_eps_in_dart(world, family, labels):
    """In nearly every trial the controller ends with eps strictly below where it began."""
    from controlbasis_plugins.dart.objects import sample_object

    rng = np.random.default_rng(7)
    lowered, trials = 0, 8
    for _ in range(trials):
        world.reseed(rng)
        world.reset(sample_object(family, rng), float(rng.uniform(-math.pi, math.pi)))
        world.place(list(labels))
        controller = GraspController(labels, ControllerParams())
        controller.begin()
        start = controller.residual(world)
        if start is None:
            continue
        while controller.status is Status.RUNNING and world.probes < 50:
            controller.step(world)
        end = controller.residual(world)
        lowered += end is not None and end < start  # strictly: a controller that never moves lowers nothing
        assert all(len(o) == 2 and math.isfinite(o[0]) and math.isfinite(o[1]) for o in controller.observations)
    assert lowered >= trials - 2, f"eps rose in {trials - lowered} of {trials} trials"


def test_curvature_is_learned_from_probes(world):
    from controlbasis_plugins.dart.objects import cylinder

    world.reseed(np.random.default_rng(1))
    world.reset(cylinder(0.03, 0.06), 0.4)
    world.place(["T", "1"])
    controller = GraspController(("T", "1"), ControllerParams(prior_curvature=5.0))
    controller.begin()
    for _ in range(6):
        if controller.step(world).status is not Status.RUNNING:
            break
    moved = [label for label in ("T", "1") if controller.curvature[label] != 5.0]
    assert moved, "no probe updated the curvature estimate"
    for label in moved:
        assert controller.curvature[label] > 10.0  # towards 1/r = 33 from the prior 5



def test_model_step_is_the_exact_minimiser_on_flat_faces():
    # Flat faces (no curvature): rho is linear in the move, eps quadratic, so the Gauss-Newton
    # step lands exactly on the minimum along the descent direction: the two contacts in line.
    controller = GraspController(("A", "B"), ControllerParams(prior_curvature=0.0))
    controller.begin()
    points = np.array([[0.0, -0.02, 0.0], [0.01, 0.02, 0.0]])
    normals = np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]])
    gradient = controller.residual_gradient(points, normals)
    u = -gradient[0] / np.linalg.norm(gradient[0])
    step = controller.model_step(points, normals, 0, u, float(np.linalg.norm(gradient[0])))
    ts = np.linspace(0.0, 0.03, 3001)
    eps = [squared_residual(points + np.outer([1.0, 0.0], t * u), normals) for t in ts]
    assert step == pytest.approx(ts[int(np.argmin(eps))], abs=2e-5)
    assert step == pytest.approx(0.01, rel=1e-3)


def test_model_step_vanishes_at_a_minimum_where_eps_stays_positive():
    # Two contacts on faces 60 degrees apart (a triangle's two sides): the forces never
    # cancel, eps > 0 at the minimum; approaching it the step shrinks with the gradient.
    controller = GraspController(("A", "B"), ControllerParams(prior_curvature=0.0))
    controller.begin()
    n1 = np.array([math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    n2 = np.array([-math.cos(math.radians(30)), math.sin(math.radians(30)), 0.0])
    steps, extrapolations = [], []
    for offset in (0.004, 0.001, 0.00025):
        points = np.array([[-0.02 * n1[0], -0.02 * n1[1] + offset, 0.0], [-0.02 * n2[0], -0.02 * n2[1], 0.0]])
        normals = np.array([n1, n2])
        gradient = controller.residual_gradient(points, normals)
        i = int(np.argmax(np.linalg.norm(gradient, axis=1)))
        slope = float(np.linalg.norm(gradient[i]))
        steps.append(controller.model_step(points, normals, i, -gradient[i] / slope, slope))
        extrapolations.append(squared_residual(points, normals) / slope)
    assert steps[0] > steps[1] > steps[2] and steps[2] < 1e-3
    assert extrapolations[2] > 10 * extrapolations[0] and extrapolations[2] > 0.05  # eps / slope: metres off the face


def test_planar_probes_follow_the_surface_within_the_grasp_plane():
    rng = np.random.default_rng(3)
    points = rng.normal(scale=0.03, size=(3, 3))
    normals = rng.normal(size=(3, 3)) * [1.0, 1.0, 0.1]
    normals[2] = [0.0, 0.0, 1.0]  # a face towards the palm: no direction across it in the plane
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    free = GraspController(tuple("ABC"), ControllerParams(planar=False))
    planar = GraspController(tuple("ABC"), ControllerParams(planar=True))
    free.begin(), planar.begin()
    full, inplane = free.residual_gradient(points, normals), planar.residual_gradient(points, normals)
    np.testing.assert_allclose(inplane[:, 2], 0.0, atol=1e-15)  # no vertical component
    np.testing.assert_allclose(np.sum(inplane * normals, axis=1), 0.0, atol=1e-15)  # tangent
    np.testing.assert_array_equal(inplane[2], 0.0)
    for i in range(2):  # the component of the full tangential gradient along the plane's tangent
        across = np.cross([0.0, 0.0, 1.0], normals[i])
        across /= np.linalg.norm(across)
        np.testing.assert_allclose(inplane[i], (full[i] @ across) * across, atol=1e-12)


def test_planar_grasps_keep_three_contacts_level_in_dart(world):
    """Noisy sensing walks free probes up and down a prism's faces; three contacts at
    different heights need friction for any internal force (their plane tilts)."""
    from controlbasis_plugins.dart.objects import sample_object
    from controlbasis_plugins.experiments.trials import run_to_convergence

    spread = {}
    for planar in (False, True):
        rng = np.random.default_rng(11)
        heights = []
        for _ in range(8):
            obj = sample_object("triangular_prism", rng)
            world.reseed(rng)
            world.reset(obj, float(rng.uniform(-math.pi, math.pi)))
            run_to_convergence(world, ("T", "1", "2"), ControllerParams(planar=planar), 50)
            z = [p[2] for p, _ in world.contacts_world().values()]
            heights.append(max(z) - min(z))
        spread[planar] = max(heights)
    assert spread[True] < 1e-3 and spread[False] > 3e-3, spread
