"""One clear message from a pydantic error, with a did-you-mean for a misspelt key."""

from typing import Annotated, Literal, Optional, Union

import pytest
from pydantic import BaseModel, ConfigDict, Field

from controlbasis.errors import ScheduleError
from controlbasis.validation import validate


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Camera(_Strict):
    noise_std: float = 0.0
    blur_sigma: float = 0.0


class Square(_Strict):
    kind: Literal["square"] = "square"
    side: float = 1.0


class Disc(_Strict):
    kind: Literal["disc"] = "disc"
    radius: float = 1.0


class Settings(_Strict):
    camera: Optional[Camera] = None
    cameras: dict[str, Camera] = {}
    shapes: list[Annotated[Union[Square, Disc], Field(discriminator="kind")]] = []
    count_of_trials: int = Field(default=1, alias="count-of-trials")


@pytest.mark.parametrize("data, pattern", [
    ({"camra": {}}, r"f: camra: unknown key \(did you mean 'camera'\?\)$"),
    ({"camera": {"noise_sd": 1}}, r"f: camera\.noise_sd: unknown key \(did you mean 'noise_std'\?\) \(got 1\)"),
    ({"cameras": {"left": {"blur_sigm": 1}}}, r"cameras\.left\.blur_sigm: unknown key \(did you mean 'blur_sigma'\?\)"),
    ({"shapes": [{"kind": "disc", "raduis": 2}]}, r"shapes\[0\]\.disc\.raduis: unknown key \(did you mean 'radius'\?\)"),
    ({"count-of-trails": 3}, r"count-of-trails: unknown key \(did you mean 'count-of-trials'\?\)"),
    ({"zzz": 3}, r"f: zzz: unknown key \(got 3\)$"),  # nothing close: no guess
])
def test_a_misspelt_key_gets_the_closest_key_of_its_table(data, pattern):
    with pytest.raises(ScheduleError, match=pattern):
        validate(Settings, data, "f", ScheduleError)
