"""One clear message from a pydantic error, with a did-you-mean for a misspelt key."""

from typing import Annotated, Literal, Optional, Union

import pytest
from pydantic import Field, Strict, ValidationError, model_validator

from controlbasis.errors import ScheduleError
from controlbasis.validation import LocatedValueError, StrictModel, validate


class Camera(StrictModel):
    noise_std: float = 0.0
    blur_sigma: float = 0.0


class Square(StrictModel):
    kind: Literal["square"] = "square"
    side: float = 1.0


class Disc(StrictModel):
    kind: Literal["disc"] = "disc"
    radius: float = 1.0


class Settings(StrictModel):
    camera: Optional[Camera] = None
    cameras: dict[str, Camera] = {}
    shapes: list[Annotated[Union[Square, Disc], Field(discriminator="kind")]] = []
    count_of_trials: int = Field(default=1, alias="count-of-trials")


@pytest.mark.parametrize("data, pattern", [
    ({"camra": {}}, r"f: camra: unknown key \(did you mean 'camera'\?\)$"),
    ({"camera": {"noise_sd": 1}}, r"f: camera\.noise_sd: unknown key \(did you mean 'noise_std'\?\) \(got 1\)"),
    ({"cameras": {"left": {"blur_sigm": 1}}}, r"cameras\.left\.blur_sigm: unknown key \(did you mean 'blur_sigma'\?\)"),
    # The union's tag is no part of the key path; the did-you-mean looks in the tagged member.
    ({"shapes": [{"kind": "disc", "raduis": 2}]}, r"shapes\[0\]\.raduis: unknown key \(did you mean 'radius'\?\)"),
    ({"count-of-trails": 3}, r"count-of-trails: unknown key \(did you mean 'count-of-trials'\?\)"),
    ({"zzz": 3}, r"f: zzz: unknown key \(got 3\)$"),  # nothing close: no guess
])
def test_a_misspelt_key_gets_the_closest_key_of_its_table(data, pattern):
    with pytest.raises(ScheduleError, match=pattern):
        validate(Settings, data, "f", ScheduleError)


@pytest.mark.parametrize("data, pattern", [
    ({"shapes": [{"side": 2}]}, r"^f: shapes\[0\]: missing key 'kind' \(one of 'square', 'disc'\)$"),
    ({"shapes": [{"kind": "dsic"}]}, (r"^f: shapes\[0\]\.kind: unknown shape kind 'dsic' \(did you mean 'disc'\?\); "
                                      r"known: 'square', 'disc'$")),
    ({"shapes": [{"kind": "disc", "radius": "big"}]}, r"^f: shapes\[0\]\.radius: .*number.* \(got 'big'\)$"),
    ({"shapes": {"kind": "disc"}}, r"^f: shapes: expected an array \(use \[\[shapes\]\] tables, not \[shapes\]\)$"),
    ({"camera": 3}, r"^f: camera: expected a table \(got 3\)$"),
])
def test_union_tags_and_container_types_read_as_toml(data, pattern):
    with pytest.raises(ScheduleError, match=pattern):
        validate(Settings, data, "f", ScheduleError)


class Pair(StrictModel):
    left: int = 0
    right: int = 0

    @model_validator(mode="after")
    def _ordered(self) -> "Pair":
        if self.left > self.right:
            raise LocatedValueError(("right",), f"must not be less than left ({self.left})", self.right)
        return self


class Holder(StrictModel):
    pairs: list[Pair] = []


def test_a_validators_error_about_one_key_is_reported_at_that_key():
    with pytest.raises(ScheduleError, match=r"^f: pairs\[1\]\.right: must not be less than left \(3\) \(got 1\)$"):
        validate(Holder, {"pairs": [{}, {"left": 3, "right": 1}]}, "f", ScheduleError)


class Table(StrictModel):
    n: int = 1
    x: float = 0.0
    flag: bool = False
    exact: Annotated[int, Strict()] = 0  # pydantic's own strictness: its message stands


@pytest.mark.parametrize("data, pattern", [
    ({"n": "5"}, r"^f: n: expected a number \(got '5'\)$"),
    ({"n": 2.5}, r"^f: n: expected an integer \(got 2.5\)$"),
    ({"x": True}, r"^f: x: expected a number \(got True\)$"),
    ({"flag": 1}, r"^f: flag: expected true or false \(got 1\)$"),
    ({"exact": "5"}, r"^f: exact: Input should be a valid integer \(got '5'\)$"),
    ({"flg": 1, "n": "5"}, r"^f: flg: unknown key \(did you mean 'flag'\?\) \(got 1\)$"),  # the key first
])
def test_a_strict_model_takes_the_files_own_types_and_no_unknown_key(data, pattern):
    with pytest.raises(ScheduleError, match=pattern):
        validate(Table, data, "f", ScheduleError)


def test_a_strict_model_takes_an_integer_for_a_float_and_is_frozen():
    table = validate(Table, {"x": 2, "n": 3, "flag": True}, "f", ScheduleError)
    assert (table.x, type(table.x), table.n, table.flag) == (2.0, float, 3, True)
    with pytest.raises(ValidationError, match="frozen"):
        table.n = 4
