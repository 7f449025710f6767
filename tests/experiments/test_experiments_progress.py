"""Long phases report on stderr: status lines where stderr is a pipe or a file."""

from __future__ import annotations

import io
import sys

from controlbasis_plugins.experiments.progress import progress_bar


def _captured(monkeypatch, tty: bool) -> io.StringIO:
    stream = io.StringIO()
    stream.isatty = lambda: tty  # type: ignore[method-assign]
    monkeypatch.setattr(sys, "stderr", stream)
    return stream


def test_a_phase_off_a_terminal_prints_a_line_at_its_start_and_its_end(monkeypatch):
    stream = _captured(monkeypatch, tty=False)
    with progress_bar(3, "native trials") as bar:
        for _ in range(3):
            bar.update()
        bar.set_postfix_str("learned 0.93")
    lines = stream.getvalue().splitlines()
    assert lines[0] == "native trials: 3 trials ..."
    assert lines[1].startswith("native trials: 3 of 3 in ") and lines[1].endswith(" s (learned 0.93)")
    assert len(lines) == 2


def test_a_disabled_phase_prints_nothing(monkeypatch):
    stream = _captured(monkeypatch, tty=False)
    with progress_bar(3, "native trials", enabled=False) as bar:
        bar.update()
    assert stream.getvalue() == ""


def test_an_interrupted_phase_prints_no_end_line(monkeypatch):
    stream = _captured(monkeypatch, tty=False)
    try:
        with progress_bar(5, "training") as bar:
            bar.update()
            raise KeyboardInterrupt
    except KeyboardInterrupt:
        pass
    assert stream.getvalue().splitlines() == ["training: 5 trials ..."]
