"""The linear-light morph's sRGB tables (core.morph.light) against the exact curves in float64,
and linear-light frames against decode / morph in file values / encode with the exact float32 curves.
Measured errors are stated next to each bound."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from keyanim_addon.core.common import colour
from keyanim_addon.core.morph import frames as morph, light
from .morph_bench import bench_module


def exact_decode(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 decode in float64, written out here (not the module's table builder)."""
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.04045, v / 12.92, np.abs((v + 0.055) / 1.055) ** 2.4)


def exact_encode(v: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 encode in float64."""
    v = np.asarray(v, np.float64)
    return np.where(v <= 0.0031308, v * 12.92, 1.055 * np.abs(v) ** (1 / 2.4) - 0.055)


DENSE = np.linspace(0.0, 1.0, 1_000_001, dtype=np.float32)


@pytest.mark.parametrize("decode, exact, power, bound", [
    (True, exact_decode, colour.srgb_to_linear, 1.5e-7),     # measured 1.3e-7 (power: 2.4e-7)
    (False, exact_encode, colour.linear_to_srgb, 1.5e-7),    # measured 7.9e-8 (power: 1.5e-7)
])
def test_tables_are_as_close_to_the_exact_curve_as_the_power_functions(decode, exact, power, bound):
    got = light.convert(DENSE.reshape(1, -1, 1), decode, premultiplied=False).ravel()
    want = exact(DENSE)
    assert np.abs(got - want).max() < bound
    assert np.abs(got - want).max() <= np.abs(power(DENSE) - want).max() + 2e-8


def test_every_16_bit_value_decodes_and_encodes_back_within_float32_round_off():
    v = (np.arange(65536) / 65535).astype(np.float32)
    got = light.convert(v.reshape(1, -1, 1), True, premultiplied=False).ravel()
    want = exact_decode(v)
    assert np.abs(got - want).max() < 1.5e-7                # measured 1.3e-7, a 16-bit step is 1.5e-5
    # dark values too: the toe's end is a table node, so no cell rounds the kink off (relative
    # errors stay near 1e-6, about 3e-8 once encoded again)
    assert np.all(np.abs(got - want) <= 1.2e-6 * want + 1e-12)   # measured relative 9.8e-7
    back = light.convert(got.reshape(1, -1, 1), False, False).ravel()
    assert np.abs(back - v).max() < 2e-7                    # measured 6.0e-8 (power functions: 8.9e-8)


def test_values_outside_0_1_take_the_exact_curves():
    v = np.array([-0.5, -1e-3, 1.0 + 1e-6, 1.5, 40.0], np.float32).reshape(1, -1, 1)
    for decode, power in ((True, colour.srgb_to_linear), (False, colour.linear_to_srgb)):
        got = light.convert(v, decode, premultiplied=False)
        assert np.array_equal(got, power(v))


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**32 - 1), channels=st.sampled_from([1, 2, 3, 4]),
       opaque=st.booleans())
def test_images_match_the_colour_module_and_keep_alpha_bit_for_bit(seed, channels, opaque):
    rng = np.random.default_rng(seed)
    img = rng.random((37, 53, channels), dtype=np.float32)
    has_alpha = channels in (2, 4)
    if has_alpha:
        img[..., -1] = 1.0 if opaque else rng.choice([0.0, 0.3, 1.0], img.shape[:2])
        img[..., :-1] *= img[..., -1:]                       # premultiplied: colour <= alpha
    for decode in (True, False):
        want = (colour.decode_image if decode else colour.encode_image)(img, premultiplied=True)
        got = light.convert(img, decode, premultiplied=True)
        assert np.abs(got - want).max() < 6e-7               # measured up to 3.0e-7 (both float32)
        if has_alpha:
            assert np.array_equal(got[..., -1], img[..., -1])
            assert np.all(got[img[..., -1] == 0] == 0)       # transparent pixels stay zero


def linear_reference(img_s, img_t, spec, w, d):
    """The frame as before the tables: exact float32 decode, the file-value frame, exact encode."""
    s, t = (colour.decode_image(im, premultiplied=True) for im in (img_s, img_t))
    return colour.encode_image(morph.morph_frame(s, t, spec, w, d), premultiplied=True)


def specs(w: int, h: int) -> list:
    bench = bench_module()
    src, dst = bench.random_lines(w, h, 6, seed=3)
    mesh = bench.grid(w, h, 5)
    return [morph.MorphSpec("FEATURE", src, dst), morph.MorphSpec("MESH", mesh, bench.jittered(mesh, 0.3)),
            morph.MorphSpec("DISSOLVE")]


@pytest.mark.parametrize("method", [0, 1, 2])
def test_linear_frames_equal_decode_morph_encode_with_the_exact_curves(method):
    bench = bench_module()
    w, h = 96, 64
    s = bench.test_image(w, h).astype(np.float32) / 255
    t = s[::-1].copy()
    t[:20, :30, 3] = 0.4
    t[:20, :30, :3] *= 0.4                                  # premultiplied, partly transparent
    spec = specs(w, h)[method]
    got = morph.morph_frame(s, t, spec, 0.4, 0.7, "LINEAR")
    assert np.abs(got - linear_reference(s, t, spec, 0.4, 0.7)).max() < 5e-7   # measured <= 1.8e-7
    frames = dict(morph.morph_sequence(s, t, spec, 5, 2, 4, blend_space="LINEAR"))
    ws, ds = spec.warp(np.array([0.5])), spec.dissolve(np.array([0.5]))
    assert np.array_equal(frames[3], morph.morph_frame(s, t, spec, float(ws[0]), float(ds[0]), "LINEAR"))


def test_encode_keeps_0_and_1_exactly():
    v = np.array([[[0.0, 1.0, 0.0, 1.0]]], np.float32)
    assert np.array_equal(light.convert(v, False, premultiplied=False), v)


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**32 - 1), w=st.floats(0.0, 1.0), d=st.floats(0.0, 1.0))
def test_unit_frames_stay_in_0_1_with_alpha_1_and_encode_as_the_checked_ones(seed, w, d):
    """What frames.unit_blocks claims for opaque images in [0, 1] (feature warp with clamped borders and one
    sample, dissolve): every value of their frames in [0, 1] and alpha exactly 1, so the unit encoder (no range
    or alpha check) gives the checked encoder's frame bit for bit; mesh warps, supersampling, transparent borders
    and transparent images take the checked one."""
    rng = np.random.default_rng(seed)
    img = [rng.random((43, 67, 4), dtype=np.float32) for _ in range(2)]
    for im in img:
        im[rng.random(im.shape[:2]) < 0.2, :3] = rng.choice([0.0, 1.0])   # black and white patches
        im[..., 3] = 1.0
    src = rng.uniform(0, 60, (4, 4))
    mesh = specs(67, 43)[1]
    feature = morph.MorphSpec("FEATURE", src, src + rng.normal(0, 6, (4, 4)))
    for spec in (feature, morph.MorphSpec("DISSOLVE")):
        assert morph.unit_blocks(spec, *img)
        plain = morph._mixed(img[0], img[1], spec, w, d)
        assert plain.min() >= 0.0 and plain.max() <= 1.0 and np.all(plain[..., 3] == 1.0)
        checked = morph._mixed(img[0], img[1], spec, w, d, light.block_encoder())
        assert np.array_equal(morph._mixed(img[0], img[1], spec, w, d, light.block_encoder(unit=True)), checked)
    transparent = img[1].copy()
    transparent[0, 0] *= 0.5
    for spec, pair in ((mesh, img), (replace(feature, supersample=2), img),
                       (replace(feature, border="TRANSPARENT"), img), (feature, [img[0], transparent]),
                       (feature, [img[0], img[1] * 1.5])):
        assert not morph.unit_blocks(spec, *pair)


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**32 - 1), w=st.floats(0.0, 1.0), d=st.floats(0.0, 1.0))
def test_near_unit_frames_stay_within_rounding_of_0_1_and_encode_as_the_checked_ones(seed, w, d):
    """What frames.near_unit_blocks claims for opaque images in [0, 1] under the mesh warp (jittered meshes, and
    one compressing 16x, where the passes fall back to prefix-sum areas) and supersampled feature warps: every
    value within a few float32 steps of 2**-24 of [0, 1] and alpha within them of 1 (bound 4, measured over 260
    seeds: 3 jittered, 0 supersampled); the fallback's float32 prefix sums of up to max(H, W) pixels round by
    up to half a step of that sum, so there the bound is 2 max(H, W) steps (measured 62 at <= 90 pixels). The
    near-unit encoder (clamp beyond the table, table, alpha set to 1) gives the checked encoder's frame within
    3e-7 (measured 1.8e-7 jittered, equal supersampled; compressed 2.4e-7, bound 1e-6), alpha exactly 1;
    transparent borders and images take the checked one."""
    rng = np.random.default_rng(seed)
    h, wd = (int(n) for n in rng.integers(20, 90, 2))
    img = [rng.random((h, wd, 4), dtype=np.float32) for _ in range(2)]
    for im in img:
        im[rng.random(im.shape[:2]) < 0.2, :3] = rng.choice([0.0, 1.0])   # black and white patches
        im[..., 3] = 1.0
    bench = bench_module()
    mesh = bench.grid(wd, h, int(rng.integers(3, 7)))
    squeeze = bench.grid(wd, h, 3)
    squeeze[1, 1] = [0.97 * wd, 0.97 * h]
    src = rng.uniform(0, 60, (4, 4))
    feature = morph.MorphSpec("FEATURE", src, src + rng.normal(0, 6, (4, 4)))
    cases = [morph.MorphSpec("MESH", mesh, bench.jittered(mesh, float(rng.uniform(0.1, 0.45)), seed % 1000)),
             morph.MorphSpec("MESH", bench.grid(wd, h, 3), squeeze),
             replace(feature, supersample=2), replace(feature, supersample=3)]
    for k, spec in enumerate(cases):
        step = 2.0 ** -24 * (2 * max(h, wd) if k == 1 else 4)
        assert morph.near_unit_blocks(spec, *img) and not morph.unit_blocks(spec, *img)
        plain = morph._mixed(img[0], img[1], spec, w, d)
        assert plain.min() >= -step and plain.max() <= 1 + step
        assert np.abs(plain[..., 3] - 1).max() <= step
        checked = morph._mixed(img[0], img[1], spec, w, d, light.block_encoder())
        near = morph._mixed(img[0], img[1], spec, w, d, light.block_encoder(near_unit=True))
        assert np.abs(near - checked).max() < (1e-6 if k == 1 else 3e-7)
        assert np.all(near[..., 3] == 1.0)
    transparent = img[1].copy()
    transparent[0, 0] *= 0.5
    for spec, pair in ((replace(cases[0], border="TRANSPARENT"), img), (cases[0], [img[0], transparent]),
                       (cases[2], [img[0], img[1] * 1.5]), (feature, img)):
        assert not morph.near_unit_blocks(spec, *pair)


def test_near_unit_encoder_clamps_parts_beyond_the_table():
    """A part with a value below 0 or above NEAR_UNIT_TOP is clamped into [0, 1] before the table (a wrapped
    table index would read garbage); alpha comes out 1."""
    block = np.array([[[-1e-6, 0.5, 1.0 + 1e-3, 0.999]]], np.float32)
    light.block_encoder(near_unit=True)(block)
    assert block[0, 0, 0] == 0.0 and block[0, 0, 2] == 1.0 and block[0, 0, 3] == 1.0
    assert abs(float(block[0, 0, 1]) - float(exact_encode(0.5))) < 1.5e-7   # the table's error bound
