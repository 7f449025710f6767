"""Demo third-party plugin: a 'poke' potential needing one contact, with its control law."""

import numpy as np

from controlbasis import hookimpl
from controlbasis.contact import ProbeOutcome
from controlbasis.control import Status, StepResult
from controlbasis.resources import PotentialSpec


class Poke:
    """Slide the one finger's contact ``steps`` times by 1 mm along the hand's x axis
    (``eps``: the fraction of the slides left); FAILED if the surface ends."""

    def __init__(self, spec, params=None, steps=3):
        self.labels, self.steps, self.observations, self.done = spec.labels, steps, [], 0

    def begin(self):
        self.done = 0

    def step(self, world):
        eps = 1.0 - self.done / self.steps
        if world.probe(self.labels[0], np.array([0.001, 0.0, 0.0])).outcome is not ProbeOutcome.CONTACT:
            return StepResult(Status.FAILED, eps, 0.0, self.labels[0], "the surface ended")
        self.done += 1
        self.observations.append((eps, -1.0 / self.steps))
        status = Status.CONVERGED if self.done == self.steps else Status.RUNNING
        return StepResult(status, eps, -1.0 / self.steps, self.labels[0])


@hookimpl
def cb_potentials():
    return [PotentialSpec("demo_poke", "poke", "contact", "finger", min_count=1, max_count=1, control_law=Poke)]
