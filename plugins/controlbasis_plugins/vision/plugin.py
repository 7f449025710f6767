"""Vision: steerable Gaussian-derivative filters, learned features, von Mises mixtures."""

from __future__ import annotations

from controlbasis import hookimpl
from controlbasis.experiment import BenchmarkSpec
from controlbasis.vision import VisualFeatureFamilySpec


def _bench_vision(**options):
    from .vision_bench import run_benchmark

    return run_benchmark(**options)


def _build_edgel(settings):
    from .families import SteerableFamily

    return SteerableFamily("edgel", settings)


def _build_texel(settings):
    from .families import SteerableFamily

    return SteerableFamily("texel", settings)


@hookimpl
def cb_benchmarks():
    return [BenchmarkSpec("vision", _bench_vision,
                          "100 compound features on a 128x128 image; scipy bank for comparison")]


@hookimpl
def cb_visual_features():
    return [
        VisualFeatureFamilySpec("edgel", _build_edgel,
                                "features framed by an edgel (first-order filter responses, all scales); "
                                "compounds add edgel or texel parts"),
        VisualFeatureFamilySpec("texel", _build_texel,
                                "features framed by a texel (filter responses of orders 1-3, contrast "
                                "balanced per order); compounds add edgel or texel parts"),
    ]
