"""The WAM's kinematics and reach controller, and the BiSight stereo triangulation."""

import math

import dartpy as dart
import numpy as np

from controlbasis.robot import load_robot
from controlbasis_plugins.dart.bisight import BiSightHead
from controlbasis_plugins.dart.camera import Mesh
from controlbasis_plugins.dart.objects import cylinder
from controlbasis_plugins.dart.wam import WAMArm


def test_urdf_kinematics_match_the_dh_table():
    arm = WAMArm()
    sk = dart.utils.DartLoader().parseSkeleton(str(load_robot("wam").urdf_path.resolve()))
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(arm.lower, arm.upper)
        sk.setPositions(np.concatenate([np.zeros(3), arm.base, q]))  # floating root: rotation, translation
        assert np.allclose(sk.getBodyNode("wam_palm").getTransform().matrix(), arm.palm_pose(q), atol=1e-5)  # URDF angles to 6 decimals


def test_reach_converges_within_a_millimetre():
    arm = WAMArm()
    rng = np.random.default_rng(2)
    for _ in range(10):
        target = np.array([*rng.uniform(-0.12, 0.12, 2), 0.135])
        theta = float(rng.uniform(-math.pi, math.pi))
        q, result = arm.reach(target, theta)
        assert result.status == "converged"
        palm = arm.palm_pose(q)
        assert np.linalg.norm(palm[:3, 3] - target) <= 1e-3
        assert palm[2, 2] < -0.999  # pointing down
        assert np.all(q >= arm.lower) and np.all(q <= arm.upper)


def test_stereo_locates_a_cylinder():
    head = BiSightHead()
    rng = np.random.default_rng(0)
    for xy in ((0.0, 0.0), (0.08, -0.06), (-0.09, 0.05)):
        obj = cylinder(0.03, 0.06, xy=xy)
        estimate = head.locate([Mesh(*obj.mesh())], rng)
        assert np.linalg.norm(estimate.position[:2] - obj.pose[:2, 3]) < 0.005
        assert abs(estimate.position[2] - obj.pose[2, 3]) < 0.01
