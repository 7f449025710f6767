"""Squeeze: a normal-balancing potential, the balance metric, k-means haptic categories,
orientation-histogram features and a taxel fingertip sensor."""

from __future__ import annotations

from controlbasis import hookimpl
from controlbasis.haptics import HapticModelFamilySpec
from controlbasis.quality import GraspMetricSpec
from controlbasis.resources import PotentialSpec, ResourceType
from controlbasis.vision import VisualFeatureFamilySpec

from . import categories
from .features import OrientationHistogramFamily
from .squeeze import BalanceMetric, BalanceParameters, Squeeze, taxel_sensor


@hookimpl
def cb_resource_types():
    return [ResourceType("taxel_contact", "sensor", "a fingertip taxel array: contact position on a grid of "
                         "'pitch' m, inward normal with 'normal_noise' rad (its own noise model)", build=taxel_sensor)]


@hookimpl
def cb_potentials():
    # squeeze(T,1), squeeze(T,2), squeeze(1,2), squeeze(T,1,2) on a three-fingered hand.
    return [PotentialSpec("normal_balance", prefix="squeeze", sensor_type="taxel_contact", effector_type="finger",
                          min_count=2, description="|mean inward contact normal|^2: two contacts squeeze "
                          "antiparallel", control_law=Squeeze)]


@hookimpl
def cb_grasp_metrics():
    return [GraspMetricSpec("balance", BalanceMetric, BalanceParameters,
                            "distance to the convex hull of the unit normal wrenches; score clip(1 - value, 0, 1)")]


@hookimpl
def cb_haptic_models():
    return [HapticModelFamilySpec(categories.NAME, categories.KMeansParameters, categories.fit, categories.load,
                                  "k-means prototypes of [eps, eps_dot] per controller, smoothed tracking")]


@hookimpl
def cb_visual_features():
    return [VisualFeatureFamilySpec("orientation_histogram", OrientationHistogramFamily,
                                    "rotation-invariant gradient-direction histograms of 9x9 patches")]
