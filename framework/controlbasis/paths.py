"""Where the data folders ``robots/`` and ``schedules/`` are found.

In order:

1. the directory named by ``CONTROLBASIS_DATA`` (holding ``robots/`` and ``schedules/``);
2. the package data ``controlbasis/_data/``, read through :mod:`importlib.resources`: a
   wheel carries both folders there (``pyproject.toml`` maps the checkout's ``robots/`` and
   ``schedules/`` into it), so a virtualenv, ``pip install --user``, ``--target`` and a zip on
   ``sys.path`` all find them (a zip's are copied once per process to a temporary folder,
   since dartpy reads a URDF only from a file);
3. the checkout this package was imported from, for an editable install (this file is
   ``<checkout>/framework/controlbasis/paths.py`` beside ``<checkout>/pyproject.toml``).
"""

from __future__ import annotations

import atexit
import functools
import importlib.resources
import os
import shutil
import tempfile
from importlib.resources.abc import Traversable
from pathlib import Path

DATA_ENV = "CONTROLBASIS_DATA"
KINDS = ("robots", "schedules")


def _copy_tree(source: Traversable, target: Path) -> None:
    target.mkdir(parents=True, exist_ok=True)
    for entry in source.iterdir():
        if entry.is_dir():
            _copy_tree(entry, target / entry.name)
        else:
            (target / entry.name).write_bytes(entry.read_bytes())


@functools.cache
def package_data_root() -> Path | None:
    """``controlbasis/_data`` of an installed wheel as a directory, or None (an editable
    install has none). Package data that are not files (a zip) are copied to a temporary
    folder, removed when the process exits."""
    try:
        root = importlib.resources.files("controlbasis").joinpath("_data")
    except (ModuleNotFoundError, TypeError):  # pragma: no cover - no importable package
        return None
    if not root.is_dir():
        return None
    if isinstance(root, Path):
        return root
    copy = Path(tempfile.mkdtemp(prefix="controlbasis-data-"))
    atexit.register(shutil.rmtree, copy, ignore_errors=True)
    for kind in KINDS:
        if root.joinpath(kind).is_dir():
            _copy_tree(root.joinpath(kind), copy / kind)
    return copy


def checkout_root() -> Path | None:
    """The checkout of an editable install, or None when this module was not imported from
    ``<checkout>/framework/controlbasis``."""
    here = Path(__file__).resolve().parent
    root = here.parents[1]
    if here.name == "controlbasis" and here.parent.name == "framework" and (root / "pyproject.toml").is_file():
        return root
    return None


def data_roots() -> list[Path]:
    """Candidate directories that may hold ``robots/`` and ``schedules/``, best first."""
    roots = []
    if os.environ.get(DATA_ENV):
        roots.append(Path(os.environ[DATA_ENV]))
    for root in (package_data_root(), checkout_root()):
        if root is not None:
            roots.append(root)
    return roots


def data_dir(kind: str) -> Path:
    """The first existing ``<root>/<kind>`` directory (``kind``: robots or schedules); when
    none exists, where the best root would hold it (callers then report it missing)."""
    roots = data_roots()
    for root in roots:
        if (root / kind).is_dir():
            return root / kind
    return (roots[0] if roots else Path.cwd()) / kind


def robots_dir() -> Path:
    return data_dir("robots")


def schedules_dir() -> Path:
    return data_dir("schedules")
