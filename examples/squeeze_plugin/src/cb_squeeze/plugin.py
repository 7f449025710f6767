"""Squeeze: a normal-balancing potential, the balance metric, k-means haptic categories,
orientation-histogram features and a taxel fingertip sensor (module docstrings: contracts)."""

from controlbasis import hookimpl
from controlbasis.haptics import HapticModelFamilySpec
from controlbasis.quality import GraspMetricSpec
from controlbasis.resources import PotentialSpec, ResourceType
from controlbasis.vision import VisualFeatureFamilySpec

from . import categories
from .features import OrientationHistogramFamily
from .squeeze import BalanceMetric, BalanceParameters, Squeeze, TaxelSensor


@hookimpl
def cb_resource_types():
    return [ResourceType("taxel_contact", "sensor", "fingertip taxels with their own noise", build=TaxelSensor,
                         provides="contact")]  # the built-in wrench residual binds them too


@hookimpl
def cb_potentials():  # squeeze(T,1), squeeze(T,2), squeeze(1,2), squeeze(T,1,2) on a three-fingered hand
    return [PotentialSpec("normal_balance", "squeeze", "contact", "finger", min_count=2, control_law=Squeeze,
                          description="|mean inward normal|^2: two contacts squeeze antiparallel")]


@hookimpl
def cb_grasp_metrics():
    return [GraspMetricSpec("balance", BalanceMetric, BalanceParameters, "least net wrench of normal forces")]


@hookimpl
def cb_haptic_models():
    return [HapticModelFamilySpec(categories.NAME, categories.KMeansParameters, categories.fit, categories.load,
                                  "k-means prototypes of [eps, eps_dot], smoothed tracking")]


@hookimpl
def cb_visual_features():
    return [VisualFeatureFamilySpec("orientation_histogram", OrientationHistogramFamily,
                                    "rotation-invariant gradient-direction histograms of 9x9 patches")]
