"""Artifacts are written atomically with the permissions of a plain ``open``."""

import os
import stat

import numpy as np

from controlbasis.artifacts import read_json, read_npz, write_json, write_npz


def test_artifacts_get_the_mode_of_a_plain_open(tmp_path):
    mask = os.umask(0)
    os.umask(mask)
    (tmp_path / "plain").write_text("")
    expected = stat.S_IMODE((tmp_path / "plain").stat().st_mode)
    write_json(tmp_path / "a.json", {"x": 1})
    write_npz(tmp_path / "a.npz", x=np.arange(3))
    for name in ("a.json", "a.npz"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == expected == 0o666 & ~mask
    assert read_json(tmp_path / "a.json") == {"x": 1}
    assert read_npz(tmp_path / "a.npz")["x"].tolist() == [0, 1, 2]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temporary left
