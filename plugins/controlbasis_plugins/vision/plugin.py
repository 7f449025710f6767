"""Vision: steerable Gaussian-derivative filters, learned features, von Mises mixtures."""

from __future__ import annotations

from controlbasis import hookimpl
from controlbasis.experiment import BenchmarkSpec


def _bench_vision(**options):
    from .vision_bench import run_benchmark

    return run_benchmark(**options)


@hookimpl
def cb_benchmarks():
    return [BenchmarkSpec("vision", _bench_vision,
                          "100 compound features on a 128x128 image; scipy bank for comparison")]
