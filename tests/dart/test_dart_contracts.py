"""Every hand under robots/: its world keeps the
ContactWorld contract and every controller of its basis the Controller contract
(controlbasis.checks, run over the built-ins as a plugin author runs them over theirs)."""

from __future__ import annotations

import numpy as np
import pytest

from controlbasis import Kernel
from controlbasis.checks import check_controller, check_world
from controlbasis.paths import robots_dir
from controlbasis_plugins.dart.objects import sample_object



def _is_hand(name: str) -> bool:
    """Fingertip contact sensors and no arm: a hand with a world of its own (the WAM's
    folder describes Magilla's arm with its hand; the magilla experiment composes them)."""
    robot = Kernel.shared().robot(name)
    return any(s.type == "contact" for s in robot.sensors) and not any(e.type == "arm" for e in robot.effectors)


HANDS = sorted(p.parent.name for p in robots_dir().glob("*/robot.toml") if _is_hand(p.parent.name))


def test_the_hands_are_found():
    assert {"salisbury", "barrett_bh8"} <= set(HANDS)


@pytest.fixture(scope="module", params=HANDS)
def hand(request):
    kernel = Kernel.shared()
    world = kernel.world(request.param, position_noise=0.0005, normal_noise=0.02, rng=np.random.default_rng(0))
    return kernel, request.param, world


@pytest.mark.parametrize("family", ["cylinder", "rectangular_prism", "triangular_prism"])
def test_every_world_keeps_the_contact_world_contract(hand, family):
    _, _, world = hand
    check_world(world, sample_object(family, np.random.default_rng(3)), theta_h=0.4, seed=5)


def test_every_controller_keeps_the_controller_contract(hand):
    kernel, robot, world = hand
    obj = sample_object("rectangular_prism", np.random.default_rng(4))
    budget = 12 if robot == "barrett_bh8" else 50  # the Barrett world presses in physics: slow probes

    for spec in kernel.basis(robot):
        def prepare(labels=spec.labels):
            world.reseed(np.random.default_rng(6))
            world.reset(obj, 0.2)
            world.place(labels)

        check_controller(lambda spec=spec: kernel.controller(spec), world, prepare, budget)
