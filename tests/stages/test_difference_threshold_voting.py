import cv2
import numpy as np
import pytest

from stages.difference import absolute_difference, intensity
from stages.threshold import bdf_threshold, binary_difference, exceeds, exceeds_planes
from stages.voting import VoteCounter, vote_count, voted_mask


def test_adf_is_absolute_difference_without_wraparound():
    a = np.array([[0, 10, 200]], np.uint8)
    b = np.array([[5, 3, 255]], np.uint8)
    assert absolute_difference(a, b).tolist() == [[5, 7, 55]]


def test_colour_adf_is_largest_channel_difference():
    a = np.zeros((1, 1, 3), np.uint8)
    b = np.array([[[10, 40, 20]]], np.uint8)
    assert absolute_difference(intensity(a, "colour"), intensity(b, "colour")).tolist() == [[40]]


def test_grey_is_luma():
    red = np.zeros((2, 2, 3), np.uint8)
    red[..., 0] = 255
    assert intensity(red).dtype == np.uint8 and intensity(red)[0, 0] == 76  # 0.299 * 255


def test_adf_validation():
    with pytest.raises(ValueError, match="differ in shape"):
        absolute_difference(np.zeros((2, 2), np.uint8), np.zeros((2, 3), np.uint8))
    with pytest.raises(ValueError, match="uint8"):
        absolute_difference(np.zeros((2, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError, match=r"\(H, W, 3\)"):
        intensity(np.zeros((4, 4), np.uint8))
    with pytest.raises(ValueError, match="unknown intensity"):
        intensity(np.zeros((4, 4, 3), np.uint8), "hsv")


def test_bdf_threshold_is_mean_plus_k_std(rng):
    adf = rng.integers(0, 256, (40, 50)).astype(np.uint8)
    assert bdf_threshold(adf, 1.0) == pytest.approx(adf.mean() + adf.std())
    assert bdf_threshold(adf, 2.0) == pytest.approx(adf.mean() + 2 * adf.std())
    assert np.array_equal(binary_difference(adf, 1.0), adf > adf.mean() + adf.std())


def test_bdf_marks_a_changed_block():
    adf = np.zeros((20, 20), np.uint8)
    adf[5:10, 5:10] = 100
    bdf = binary_difference(adf)
    assert bdf.sum() == 25 and bdf[5:10, 5:10].all()


def test_bdf_validation():
    with pytest.raises(ValueError, match="k"):
        binary_difference(np.zeros((3, 3), np.uint8), -1)
    with pytest.raises(ValueError, match="2-D"):
        binary_difference(np.zeros((3, 3, 3), np.uint8))


def test_vote_counts_and_ratio():
    bdfs = [np.zeros((1, 4), bool) for _ in range(20)]
    for i, b in enumerate(bdfs):
        b[0, 0] = True  # 20 of 20
        b[0, 1] = i < 13  # 13 of 20 = 0.65: not above
        b[0, 2] = i < 14  # 14 of 20 > 13
    count, n = vote_count(iter(bdfs))
    assert n == 20 and count.tolist() == [[20, 13, 14, 0]] and count.dtype == np.uint16
    assert voted_mask(count, n, 0.65).tolist() == [[True, False, True, False]]


def test_vote_validation():
    with pytest.raises(ValueError, match="at least one BDF"):
        vote_count([])
    with pytest.raises(ValueError, match="shape"):
        vote_count([np.zeros((2, 2), bool), np.zeros((3, 2), bool)])
    with pytest.raises(ValueError, match="tau_c"):
        voted_mask(np.zeros((2, 2), np.uint16), 3, 0.0)
    with pytest.raises(ValueError, match="tau_c"):
        voted_mask(np.zeros((2, 2), np.uint16), 3, 1.2)


def test_vote_counter_equals_the_plain_sum_past_its_uint8_flush(rng):
    # 300 BDFs: the uint8 partial count is flushed into the uint16 total once on the way
    bdfs = [rng.random((7, 9)) < p for p in np.linspace(0.05, 0.95, 300)]
    for b in bdfs:
        b[0, 0] = True  # one pixel marked by every BDF reaches 300, past uint8
    counter = VoteCounter((7, 9))
    plain = np.zeros((7, 9), np.int64)
    for k, b in enumerate(bdfs):
        counter.add(b if k % 2 else b.view(np.uint8))  # bool and 0/1 uint8 alike
        plain += b
        if k in (0, 254, 255, 299):
            assert np.array_equal(counter.count, plain) and counter.count.dtype == np.uint16
    assert counter.n == 300 and counter.count.max() == 300
    with pytest.raises(ValueError, match="shape"):
        counter.add(np.zeros((7, 8), bool))
    with pytest.raises(ValueError, match="bool or 0/1 uint8"):
        counter.add(np.zeros((7, 9), np.int32))


def test_noise_limit_bdfs_are_zero_one_and_equal_on_planes_and_pixels(rng):
    query = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    other = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    limit = rng.integers(0, 256, (12, 16, 3), dtype=np.uint8)
    adf = absolute_difference(query, other, per_channel=True)
    expected = (adf > limit).any(axis=2)
    pixels = exceeds(adf, limit)
    planes = exceeds_planes(cv2.split(query), cv2.split(other), cv2.split(limit))
    assert np.array_equal(pixels, expected) and np.array_equal(planes, expected)
    for bdf in (pixels, planes, exceeds(adf[..., 0], limit[..., 0])):
        assert set(np.unique(bdf.view(np.uint8))) <= {0, 1}  # counts when viewed as bytes
    count, n = vote_count([pixels, planes])
    assert n == 2 and np.array_equal(count, 2 * expected)
    with pytest.raises(ValueError, match="as many of each"):
        exceeds_planes(cv2.split(query), cv2.split(other)[:2], cv2.split(limit))
