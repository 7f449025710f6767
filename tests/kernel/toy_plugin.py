"""A toy plugin for kernel tests: touch sensors, fingers and a squeeze potential."""

from controlbasis import hookimpl
from controlbasis.contact import ObjectFamily
from controlbasis.resources import PotentialSpec, ResourceType


def block(rng):
    """A test block: its side in m."""
    return {"side": float(rng.uniform(0.03, 0.06))}


@hookimpl
def cb_resource_types():
    return [ResourceType("test_touch", "sensor", "a binary touch sensor"), ResourceType("test_finger", "effector")]


@hookimpl
def cb_potentials():
    return [PotentialSpec("squeeze", "squeeze", "test_touch", "test_finger", min_count=2)]


@hookimpl
def cb_object_families():
    return [ObjectFamily("test_block", block, "cubes 3-6 cm a side")]
