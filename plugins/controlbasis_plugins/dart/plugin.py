"""DART world: fingertip contact sensors, finger effectors, the paper's three object families."""

from __future__ import annotations

from controlbasis import hookimpl
from controlbasis.contact import WorldSpec
from controlbasis.experiment import BenchmarkSpec
from controlbasis.resources import ResourceType

FAMILIES = ("cylinder", "rectangular_prism", "triangular_prism")


@hookimpl
def cb_resource_types():
    return [
        ResourceType("contact", "sensor", "fingertip contact position and inward normal (Brock-style tactile sensor)"),
        ResourceType("finger", "effector", "a finger probing with guarded moves (inverse kinematics in DART)"),
    ]


def _salisbury_world(robot_dir, **options):
    from .world import GraspWorld

    return GraspWorld(robot_dir, **options)


def _barrett_world(robot_dir, **options):
    from .barrett import BarrettWorld

    return BarrettWorld(robot_dir, **options)


@hookimpl
def cb_worlds():
    # Built lazily: naming the worlds must not import dartpy.
    return [
        WorldSpec("dart_grasp", _salisbury_world, "a three-fingered hand with Brock-style tactile fingertips "
                  "(the Salisbury hand) probing one object in DART"),
        WorldSpec("dart_barrett", _barrett_world, "the Barrett BH8 with Nano17 fingertip force/torque sensing, "
                  "contacts recovered from wrenches, in DART"),
    ]


@hookimpl
def cb_object_families():
    return list(FAMILIES)


def _bench_probe(**options):
    from .probe_bench import run_benchmark

    return run_benchmark(**options)


@hookimpl
def cb_benchmarks():
    return [BenchmarkSpec("probe", _bench_probe, "probes per second in the DART grasp world")]
