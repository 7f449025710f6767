"""The grasp experiments' headline: the stats vocabulary the run machinery shows first."""

from __future__ import annotations

from controlbasis.kernel import Kernel
from controlbasis_plugins.experiments.common import STATS_HEADLINE, stats_lines


def test_the_headline_lists_every_policys_stats_block_but_not_the_families():
    block = {"n": 40, "frac_above_0_7": 0.925, "mean_score": 0.9, "std_score": 0.2, "median_probes": 8.5}
    summary = {"seed": 3, "grasp": block, "evaluation": {"native": block, "learned": {**block, "frac_above_0_7": None},
                                                        "fixed_order": {"order": ["a"]}},
               "per_object": {"cylinder": block, "prism": {"learned": block}}, "timing": {"wall_s": 1.0}}
    assert stats_lines(summary) == [
        "  grasp               0.93 above 0.7, mean score 0.900, median 8.5 probes (n=40)",
        "  evaluation.native   0.93 above 0.7, mean score 0.900, median 8.5 probes (n=40)",
        "  evaluation.learned  no trials, mean score 0.900, median 8.5 probes (n=40)",
    ]
    assert stats_lines({"steps": 2}) == []


def test_every_grasp_experiment_names_the_stats_headline():
    experiments = Kernel().experiments
    grasp = ("native", "haptic_grasp", "visual_context", "trajectory", "magilla_reach_grasp")
    assert {name: experiments[name].headline for name in grasp} == dict.fromkeys(grasp, STATS_HEADLINE)
    assert STATS_HEADLINE.figures == ("frac_above_0_7", "mean_score")
