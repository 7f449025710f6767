"""Primitive and compound features: presence, orientation, sampling, JSON."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from controlbasis.errors import VisionError
from controlbasis_plugins.vision.features import (
    Feature,
    Part,
    Primitive,
    compile_features,
    evaluate,
    evaluate_all,
    expand,
    measure_image,
    presence_map,
    presence_maps,
    random_primitive,
    salient_points,
)
from controlbasis_plugins.vision.filters import FilterBank, texel_vector
from controlbasis_plugins.vision.vision_bench import benchmark_features, reference_presence_maps, render_shape


@pytest.fixture(scope="module")
def bank():
    return FilterBank((1.0, 2.0, 4.0))


@pytest.fixture(scope="module")
def triangle():
    return render_shape("triangle", 0.4, np.random.default_rng(0), noise=0.02)


@pytest.fixture(scope="module")
def responses(triangle, bank):
    return measure_image(triangle, bank)


def compound(responses, rng, order=3):
    feature = random_primitive(responses, rng)
    while feature.order < order:
        feature = expand(feature, responses, rng)
        assert feature is not None
    return feature


def test_salient_points_are_edge_pixels_strongest_first():
    y, x = np.mgrid[0:40, 0:40].astype(float)
    # Two vertical steps of different contrast; their gradient peaks at x = 12 and x = 27.
    image = np.tanh((x - 12.5) / 1.0) + 0.5 * np.tanh((x - 27.5) / 1.0)
    r = FilterBank((1.5,), dtype=np.float64).responses(image)[0]
    pts = salient_points(r[0], r[1], 1000, border=3)
    assert set(np.unique(pts[:, 0])) <= {12, 13, 27, 28}  # one-pixel-wide outlines
    assert np.all(pts[:20, 0] <= 13)  # the stronger edge first
    assert pts[:, 1].min() >= 3 and pts[:, 1].max() <= 36
    assert len(salient_points(r[0], r[1], 5, border=3)) == 5
    # Weak edges (below min_fraction of the strongest) are dropped.
    assert set(np.unique(salient_points(r[0], r[1], 1000, 3, min_fraction=0.9)[:, 0])) <= {12, 13}


def test_salient_points_repeat_under_rotation(bank):
    """Every edge point of an object has a counterpart within 1.5 px after rotating it."""
    a = measure_image(render_shape("rectangle", 0.0, np.random.default_rng(1), jitter=0.0), bank)
    points = a.points - 64.0
    for angle in (0.5, 2.0):
        b = measure_image(render_shape("rectangle", angle, np.random.default_rng(1), jitter=0.0), bank)
        c, s = math.cos(angle), math.sin(angle)
        mapped = points @ np.array([[c, s], [-s, c]]) + 64.0
        nearest = np.min(np.hypot(*(b.points[None] - mapped[:, None]).transpose(2, 0, 1)), axis=1)
        assert np.mean(nearest <= 1.5) > 0.9


def test_salient_points_match_a_direct_non_maximum_suppression():
    """salient_points (candidates first, flat indices) against neighbour lookups with clipped indices."""
    rng = np.random.default_rng(12)
    gx = rng.normal(size=(30, 40)).astype(np.float32)
    gy = rng.normal(size=(30, 40)).astype(np.float32)
    mag = np.hypot(gx, gy)
    axis = np.rint(np.arctan2(gy, gx) / (np.pi / 4)).astype(int) % 4
    dx, dy = np.array([1, 1, 0, -1])[axis], np.array([0, 1, 1, 1])[axis]
    ys, xs = np.mgrid[0:30, 0:40]
    ahead = mag[np.clip(ys + dy, 0, 29), np.clip(xs + dx, 0, 39)]
    behind = mag[np.clip(ys - dy, 0, 29), np.clip(xs - dx, 0, 39)]
    keep = (mag >= ahead) & (mag > behind) & (mag >= 0.1 * mag.max())
    for border in (0, 2):
        expected = keep.copy()
        if border:
            expected[:border] = expected[-border:] = False
            expected[:, :border] = expected[:, -border:] = False
        y, x = np.nonzero(expected)
        order = np.argsort(-mag[y, x], kind="stable")
        np.testing.assert_array_equal(salient_points(gx, gy, 10_000, border), np.stack([x[order], y[order]], axis=1))


def test_measure_image_shapes(responses):
    n = len(responses.points)
    assert 100 < n <= 256  # the outline of a 60-pixel triangle
    assert responses.responses.shape == (3, 9, 128, 128)
    assert responses.orientations.shape == responses.valid.shape == (n, 3)
    assert responses.point_responses.shape == (n, 3, 9)


def test_random_primitive_is_fully_present_in_its_image(responses):
    rng = np.random.default_rng(1)
    for _ in range(10):
        feature = random_primitive(responses, rng)
        presence, theta, index = evaluate(feature, responses)
        assert feature.order == 1
        assert presence == pytest.approx(1.0, abs=1e-6)
        assert theta == pytest.approx(responses.orientations[index, feature.reference.scale])


def test_presence_is_the_clipped_cosine(responses):
    rng = np.random.default_rng(2)
    feature = random_primitive(responses, rng, kind="texel", scale=1)
    score, _ = presence_map(feature, responses)
    vectors = texel_vector(responses.point_responses, responses.orientations[:, 1])
    assert np.all((score >= 0) & (score <= 1))
    # The negated pattern is absent wherever the pattern is present.
    negated = Feature(Primitive("texel", 1, -feature.reference.pattern))
    neg_score, _ = presence_map(negated, responses)
    assert np.all(np.minimum(score, neg_score) == 0.0)
    assert vectors.shape == (len(responses.points), 27)


def test_expand_adds_a_part_without_losing_presence(responses):
    rng = np.random.default_rng(3)
    base = random_primitive(responses, rng)
    bigger = expand(base, responses, rng, min_distance=4.0, max_distance=25.0)
    assert bigger is not None and bigger.order == 2 and bigger.reference is base.reference
    part = bigger.parts[0]
    assert 4.0 <= part.distance <= 25.0
    assert evaluate(bigger, responses)[0] == pytest.approx(evaluate(base, responses)[0], abs=1e-5)
    assert expand(bigger, responses, rng).order == 3


def test_compound_presence_is_the_minimum_over_parts(responses):
    rng = np.random.default_rng(4)
    feature = compound(responses, rng, order=3)
    full, _ = presence_map(feature, responses)
    partial = [presence_map(Feature(feature.reference, feature.parts[:k]), responses)[0] for k in range(3)]
    assert np.all(full <= partial[1] + 1e-12) and np.all(partial[1] <= partial[0] + 1e-12)
    # A part placed far outside the image is absent, so the whole feature is.
    away = Part(feature.parts[0].primitive, 500.0, 0.0, 0.0)
    assert evaluate(Feature(feature.reference, (away,)), responses) == (0.0, pytest.approx(math.nan, nan_ok=True), -1)


def test_batched_evaluation_equals_one_by_one(responses):
    rng = np.random.default_rng(5)
    features = [compound(responses, rng, order=int(rng.integers(1, 4))) for _ in range(20)]
    presence, theta = evaluate_all(compile_features(features), responses)
    for f, p, t in zip(features, presence, theta):
        p1, t1, _ = evaluate(f, responses)
        assert p == pytest.approx(p1, abs=1e-6)
        assert (math.isnan(t) and math.isnan(t1)) or t == pytest.approx(t1)
    assert evaluate_all([], responses)[0].shape == (0,)


def test_batched_float32_evaluation_matches_the_float64_definition(bank, responses):
    """presence_maps (one gather and batched products, float32) against the direct
    float64 evaluation, part by part, on other images than the features came from --
    including features with a part outside the image and points without orientation."""
    rng = np.random.default_rng(11)
    features = [compound(responses, rng, order=int(rng.integers(1, 4))) for _ in range(30)]
    features += benchmark_features(render_shape("rectangle", 2.0, rng), bank, rng, n=20)
    far = features[0].parts[0] if features[0].parts else Part(features[0].reference, 1.0, 0.0, 0.0)
    features.append(Feature(features[1].reference, (dataclasses.replace(far, distance=300.0),)))
    batch = compile_features(features)
    images = [
        measure_image(render_shape("triangle", 2.5, rng, noise=0.04), bank),
        measure_image(render_shape("rectangle", -1.0, rng), bank),
    ]
    gone = images[0].valid.copy()
    gone[::3] = False  # as if the gradient vanished at every third point
    images.append(dataclasses.replace(images[0], valid=gone, _vectors={}))
    for image in images:
        scores, theta0 = presence_maps(batch, image)
        expected, expected_theta0 = reference_presence_maps(features, image)
        assert scores.shape == expected.shape == (len(features), len(image.points))
        np.testing.assert_allclose(scores, expected, rtol=0, atol=1e-5)  # measured: <= 4e-7
        assert np.array_equal(theta0, expected_theta0)
        assert np.all(scores[-1] == 0.0)
    assert np.all(presence_maps(batch, images[2])[0][:, ::3] == 0.0)
    assert np.any(presence_maps(batch, images[0])[0][:, ::3] > 0.5)


def test_compound_feature_is_rotation_invariant(triangle, bank, responses):
    """np.rot90 rotates the pixel grid exactly (by -90 degrees in image coordinates)."""
    rotated = measure_image(np.rot90(triangle).copy(), bank)
    rng = np.random.default_rng(6)
    for _ in range(8):
        feature = compound(responses, rng, order=3)
        p0, t0, _ = evaluate(feature, responses)
        p1, t1, _ = evaluate(feature, rotated)
        assert p1 == pytest.approx(p0, abs=0.02)
        assert abs(np.angle(np.exp(1j * (t1 - t0 + math.pi / 2)))) < 0.1


def test_feature_orientation_follows_an_arbitrary_rotation(bank):
    rng = np.random.default_rng(7)
    source = measure_image(render_shape("triangle", 0.0, rng, noise=0.01, jitter=0.0), bank)
    found = 0
    for _ in range(10):
        feature = compound(source, rng, order=2)
        _, t0, _ = evaluate(feature, source)
        for angle in (0.7, 2.0):
            img = measure_image(render_shape("triangle", angle, rng, noise=0.01, jitter=0.0), bank)
            p, t, _ = evaluate(feature, img)
            if p > 0.9:
                found += abs(np.angle(np.exp(1j * (t - t0 - angle)))) < 0.2
    assert found >= 8


def test_json_round_trip(responses):
    rng = np.random.default_rng(8)
    feature = compound(responses, rng, order=3)
    text = json.dumps(feature.to_json())
    back = Feature.from_json(json.loads(text))
    assert back.order == 3 and json.dumps(back.to_json()) == text
    assert evaluate(back, responses) == evaluate(feature, responses)


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.pop("parts"), "missing keys"),
        (lambda d: d.update(extra=1), "unexpected keys"),
        (lambda d: d["reference"].update(kind="corner"), "kind"),
        (lambda d: d["reference"].update(scale=True), "integer"),
        (lambda d: d["reference"].update(scale=7), "scale"),
        (lambda d: d["reference"].update(pattern=[0.0] * 27), "non-zero"),
        (lambda d: d["reference"].update(pattern=[1.0] * 26), "multiple of 9"),
        (lambda d: d["reference"]["pattern"].__setitem__(0, "1"), r"pattern\[0\]"),
        (lambda d: d["parts"][0].update(distance=-1.0), "distance"),
        (lambda d: d["parts"][0].update(direction=float("nan")), "direction"),
        (lambda d: d.update(parts={}), "list"),
        (lambda d: d["parts"][0]["primitive"].update(pattern=[1.0] * 18), "same number of scales"),
    ],
)
def test_from_json_rejects_malformed_data(responses, mutate, message):
    rng = np.random.default_rng(9)
    texel = random_primitive(responses, rng, kind="texel")
    data = json.loads(json.dumps(expand(texel, responses, rng, kind="texel").to_json()))
    mutate(data)
    with pytest.raises(VisionError, match=message):
        Feature.from_json(data)
    with pytest.raises(VisionError):
        Feature.from_json("feature")


def test_scale_mismatch_is_an_error(responses, triangle):
    other = measure_image(triangle, FilterBank((1.0, 2.0)))
    feature = random_primitive(responses, np.random.default_rng(10))
    with pytest.raises(VisionError, match="scales"):
        evaluate(feature, other)
