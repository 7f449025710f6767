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
    gradient = controller.descent_directions(points, normals)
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
    assert np.linalg.norm(flat.descent_directions(points, normals)) < 1e-9
    assert np.linalg.norm(curved.descent_directions(points, normals)) > 1.0


@pytest.fixture(scope="module")
def world():
    from controlbasis_plugins.dart.world import GraspWorld

    return GraspWorld("salisbury", rng=np.random.default_rng(0))


@pytest.mark.parametrize("family", ["cylinder", "rectangular_prism", "triangular_prism"])
@pytest.mark.parametrize("labels", [("T", "1"), ("T", "1", "2")])
def test_controllers_descend_eps_in_dart(world, family, labels):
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
        lowered += end is not None and end <= start
        assert controller.status in (Status.CONVERGED, Status.FAILED, Status.RUNNING)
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


def test_step_back_undoes_a_move_that_raised_eps(world):
    """With ``step_back``, a probe that raised eps is followed by one that takes the contact
    back towards where it was (the trust region's rejected step), and eps falls again."""
    from controlbasis_plugins.dart.objects import sample_object

    labels = ("T", "1", "2")
    rng = np.random.default_rng(11)
    undone = lowered = seen = 0
    for _ in range(12):
        world.reseed(rng)
        world.reset(sample_object("triangular_prism", rng), float(rng.uniform(-math.pi, math.pi)))
        world.place(list(labels))
        controller = GraspController(labels, ControllerParams(step_back=True))
        controller.begin()
        start, history = world.probes, []  # (positions before the step, its result)
        while controller.status is Status.RUNNING and world.probes - start < 40:
            before = {f: world.read(f).position.copy() for f in labels}
            history.append((before, controller.step(world)))
            if history[-1][1].reason != "stepped back":
                continue
            (origin, rise), (_, back) = history[-2], history[-1]
            assert rise.eps_dot > ControllerParams.eps_dot_tol and back.finger == rise.finger
            f = back.finger
            moved = np.linalg.norm(before[f] - origin[f])
            if moved > 2e-3:  # well above the 0.5 mm sensing noise
                returned = np.linalg.norm(world.read(f).position - origin[f])
                undone += returned < 0.5 * moved
                lowered += back.eps < rise.eps
                seen += 1
    assert seen >= 5, f"only {seen} rises of more than 2 mm in 12 trials"
    assert undone >= 0.8 * seen and lowered >= 0.8 * seen, (seen, undone, lowered)
