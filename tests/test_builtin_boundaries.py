"""The built-in plugins reach each other through the kernel's hooks, not by importing each
other's implementations. The experiments plugin still imports a few helpers of the others,
each listed here with the reason; a new cross-import fails this test until it is listed
(or, better, goes through a hook)."""

from __future__ import annotations

import ast
from pathlib import Path

import controlbasis_plugins

ROOT = Path(controlbasis_plugins.__file__).parent

ALLOWED = {
    # The grasp experiments' [parameters.control] table is the grasp controller's tuning.
    ("experiments/common.py", "grasp.controller"),
    ("experiments/visual_data.py", "grasp.controller"),  # and its version, in the data cache key
    # Figures of the built-in haptic family's context graphs.
    ("experiments/haptic.py", "haptic.context_graph"),
    # Magilla's arm, stereo head and scene rendering are not contact worlds (issue #30).
    ("experiments/magilla.py", "dart.camera"),
    ("experiments/magilla.py", "dart.bisight"),
    ("experiments/magilla.py", "dart.wam"),
    # The visual data set renders objects with the DART camera and varies triangle kinds.
    ("experiments/visual_data.py", "dart.camera"),
    ("experiments/visual_data.py", "dart.objects"),
    # The visual context learner itself (its feature families come through cb_visual_features).
    ("experiments/visual.py", "vision.learner"),
    ("experiments/visual.py", "vision.vonmises"),
    ("experiments/visual_data.py", "vision.learner"),
}


def _cross_imports():
    for path in sorted(ROOT.rglob("*.py")):
        parts = path.relative_to(ROOT).parts
        if len(parts) < 2:
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom):
                continue
            module = node.module or ""
            if node.level == 2:
                target = module
            elif node.level == 0 and module.startswith("controlbasis_plugins."):
                target = module.split(".", 1)[1]
            else:
                continue
            if target.split(".")[0] not in ("", parts[0]):
                yield "/".join(parts), target


def test_built_ins_import_no_other_built_in_beyond_the_listed_helpers():
    found = set(_cross_imports())
    assert found - ALLOWED == set(), "new cross-plugin imports: go through a hook, or list them with the reason"
    assert ALLOWED - found == set(), "listed imports that are gone: remove them from ALLOWED"
