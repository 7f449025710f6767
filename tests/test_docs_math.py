"""docs/MATH.md is the page the code cites as "MATH.md": every section it cites exists."""

import re
from pathlib import Path

ROOT = Path(__file__).parents[1]
MATH = ROOT / "docs" / "MATH.md"
# "MATH.md 2", "MATH.md section 5", "MATH.md's section 2", "docs/MATH.md 2"
CITATION = re.compile(r"MATH\.md(?:'s)?,?\s+(?:section\s+|§\s*)?(\d+)")


def cited_sections() -> dict[int, list[str]]:
    cited: dict[int, list[str]] = {}
    files = [p for folder in ("framework", "plugins", "tests", "docs") for p in (ROOT / folder).rglob("*")
             if p.suffix in {".py", ".md", ".toml"} and p != MATH and "__pycache__" not in p.parts]
    for path in files + [ROOT / "README.md"]:
        for match in CITATION.finditer(path.read_text(encoding="utf-8")):
            cited.setdefault(int(match.group(1)), []).append(path.relative_to(ROOT).as_posix())
    return cited


def test_math_md_is_in_the_repository_and_has_every_cited_section():
    assert MATH.is_file()
    text = MATH.read_text(encoding="utf-8")
    headings = {int(n) for n in re.findall(r"^## (\d+)\. ", text, flags=re.MULTILINE)}
    cited = cited_sections()
    assert cited, "no citation of MATH.md found: the pattern is out of date"
    missing = {n: where for n, where in cited.items() if n not in headings}
    assert missing == {}


def test_math_md_points_nowhere_outside_the_repository():
    text = MATH.read_text(encoding="utf-8")
    assert "seeds/" not in text and "beside this file" not in text
    assert "Robotics and Autonomous Systems" in text
