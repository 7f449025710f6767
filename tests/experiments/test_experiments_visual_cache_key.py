"""The visual data cache key holds everything its content depends on: the families' order
(the cases' order) and the robot's files (the world the labels were grasped in)."""

import shutil
from pathlib import Path

from controlbasis_plugins.experiments.common import QualityModel
from controlbasis_plugins.experiments.trials import WorldConfig
from controlbasis_plugins.experiments.visual_data import CameraModel, DataModel, DataSettings
from controlbasis_plugins.grasp.controller import ControllerParams

ROBOTS = Path(__file__).parents[2] / "robots"


def settings(objects: dict, robot: str = "salisbury") -> DataSettings:
    return DataSettings(0, DataModel(objects=objects), CameraModel(), WorldConfig(robot=robot), ControllerParams(),
                        QualityModel(beta=0.75), 20)


def test_the_order_of_the_families_is_part_of_the_key():
    a = settings({"cylinder": 2, "triangular_prism": 2})
    b = settings({"triangular_prism": 2, "cylinder": 2})
    assert a.key() != b.key() and a.key() == settings({"cylinder": 2, "triangular_prism": 2}).key()


def test_editing_the_robot_changes_the_key(tmp_path):
    shutil.copytree(ROBOTS / "salisbury", tmp_path / "hand")
    before = settings({"cylinder": 2}, str(tmp_path / "hand")).key()
    toml = tmp_path / "hand" / "robot.toml"
    toml.write_text(toml.read_text() + "\n# edited\n")
    assert settings({"cylinder": 2}, str(tmp_path / "hand")).key() != before


def test_mu0_with_its_beta_keeps_the_key_it_had_before_metrics_were_selectable():
    described = settings({"cylinder": 2}).describe()
    assert described["beta"] == 0.75 and "quality" not in described
    other = DataSettings(0, DataModel(objects={"cylinder": 2}), CameraModel(), WorldConfig(), ControllerParams(),
                         QualityModel(metric="ferrari_canny"), 20)
    assert other.describe()["quality"] == {"metric": "ferrari_canny"} and other.key() != settings({"cylinder": 2}).key()
