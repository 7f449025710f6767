"""Fixtures of the experiment tests."""

import pytest
from experiment_runs import reduced


@pytest.fixture
def reduce(tmp_path):
    """``reduce(name, key=value, ...)``: schedules/NAME.toml with those lines replaced."""
    return lambda name, **trials: reduced(name, tmp_path, **trials)


@pytest.fixture
def saved(monkeypatch):
    """The figures the experiments save, by file name (their matplotlib figures)."""
    from controlbasis_plugins.experiments import figures, visual

    out = {}
    save = figures.save

    def keep(figure, path, rect=None):
        out[path.name] = figure
        return save(figure, path, rect)

    monkeypatch.setattr(figures, "save", keep)
    monkeypatch.setattr(visual, "save", keep)
    return out
