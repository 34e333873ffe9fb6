import numpy as np
import pytest

from stages.instances import label_instances
from stages.morphology import morphological_filter
from stages.superpixels import slic_superpixels, superpixel_mask


def quadrants():
    img = np.zeros((40, 40, 3), np.uint8)
    img[:20, :20] = (255, 0, 0)
    img[:20, 20:] = (0, 255, 0)
    img[20:, :20] = (0, 0, 255)
    img[20:, 20:] = (255, 255, 0)
    return img


def test_four_colour_quadrants_give_four_superpixels():
    labels = slic_superpixels(quadrants(), n_segments=4, compactness=1, sigma=0)
    assert labels.dtype == np.int32 and labels.min() == 1
    assert len(np.unique(labels)) == 4
    for sl in [(slice(0, 20), slice(0, 20)), (slice(20, 40), slice(20, 40))]:
        assert len(np.unique(labels[sl])) == 1


def test_superpixel_rule_is_strictly_more_than_the_fraction():
    labels = np.ones((10, 10), np.int32)
    labels[:, 5:] = 2  # two superpixels of 50 pixels
    mask = np.zeros((10, 10), bool)
    mask[0, 0:3] = True  # 3 of 50 = 6 % of superpixel 1
    mask[0, 5:7] = True  # 2 of 50 = 4 % of superpixel 2
    out = superpixel_mask(mask, labels, 0.05)
    assert out[:, :5].all() and not out[:, 5:].any()
    exact = np.zeros((10, 10), bool)
    exact[0, 5:7] = True  # 2 of 50 = 4 %: with 0.04 it is not "more than"
    assert not superpixel_mask(exact, labels, 0.04).any()


def test_holes_are_filled():
    labels = np.arange(1, 50, dtype=np.int32).repeat(1).reshape(7, 7)
    mask = np.ones((7, 7), bool)
    mask[3, 3] = False  # one hole, its own superpixel
    assert superpixel_mask(mask, labels, 0.05).all()
    assert not superpixel_mask(mask, labels, 0.05, fill_holes=False)[3, 3]


def test_opening_removes_thin_parts():
    labels = np.arange(1, 401, dtype=np.int32).reshape(20, 20)
    mask = np.zeros((20, 20), bool)
    mask[2:12, 2:12] = True
    mask[15, :] = True  # a one-pixel line
    out = superpixel_mask(mask, labels, 0.05, fill_holes=False, opening_size=3)
    assert out[4:10, 4:10].all() and not out[15].any()


def test_superpixel_validation():
    with pytest.raises(ValueError, match="differ in shape"):
        superpixel_mask(np.zeros((3, 3), bool), np.ones((3, 4), np.int32))
    with pytest.raises(ValueError, match="min_fraction"):
        superpixel_mask(np.zeros((3, 3), bool), np.ones((3, 3), np.int32), 1.0)
    with pytest.raises(ValueError, match="bool"):
        superpixel_mask(np.zeros((3, 3), np.uint8), np.ones((3, 3), np.int32))
    with pytest.raises(ValueError, match="odd"):
        superpixel_mask(np.zeros((3, 3), bool), np.ones((3, 3), np.int32), opening_size=4)
    with pytest.raises(ValueError, match="n_segments"):
        slic_superpixels(quadrants(), n_segments=0)


def test_morphology_joins_near_parts_and_drops_small_components():
    mask = np.zeros((40, 40), bool)
    mask[5:15, 5:10] = True  # two halves of one object, 2 pixels apart
    mask[5:15, 12:17] = True
    mask[30, 30] = True  # a speck
    out = morphological_filter(mask, kernel_size=5, min_pixels=20)
    assert out[5:15, 5:17].all()  # the gap is closed
    assert not out[30, 30]
    assert not out[20:, :].any()
    assert out[:20][mask[:20]].all()  # nothing of a kept component is lost


def test_morphology_min_pixels_counts_dynamic_pixels_not_dilated_area():
    mask = np.zeros((30, 30), bool)
    mask[10:13, 10:13] = True  # 9 dynamic pixels, 49 after a 5x5 dilation
    assert morphological_filter(mask, 5, min_pixels=9).any()
    assert not morphological_filter(mask, 5, min_pixels=10).any()


def test_morphology_bbox_rule_and_validation():
    mask = np.zeros((30, 30), bool)
    mask[2:6, 2:6] = True
    assert not morphological_filter(mask, 3, 1, min_bbox_area=17).any()
    assert morphological_filter(mask, 3, 1, min_bbox_area=16).any()
    with pytest.raises(ValueError, match="odd"):
        morphological_filter(mask, 4)
    with pytest.raises(ValueError, match="odd"):
        morphological_filter(mask, 0)
    with pytest.raises(ValueError, match="shape"):
        morphological_filter(mask, 3, kernel_shape="hexagon")


def test_instances_are_components_above_min_area():
    mask = np.zeros((20, 20), bool)
    mask[1:5, 1:5] = True  # 16 px
    mask[10:12, 10:12] = True  # 4 px
    mask[15:20, 0:2] = True  # 10 px
    labels = label_instances(mask, min_area=10)
    assert labels.dtype == np.int32 and labels.max() == 2
    assert set(np.unique(labels[1:5, 1:5])) == {1} and set(np.unique(labels[15:20, 0:2])) == {2}
    assert labels[10, 10] == 0


def test_instances_connectivity():
    mask = np.eye(4, dtype=bool)
    assert label_instances(mask, 0, connectivity=8).max() == 1
    assert label_instances(mask, 0, connectivity=4).max() == 4
    with pytest.raises(ValueError, match="connectivity"):
        label_instances(mask, connectivity=6)


def _blobs(seed: int, shape=(120, 160)) -> np.ndarray:
    """Random discs and rings, some touching the frame's edges, some with holes."""
    import cv2

    rng = np.random.default_rng(seed)
    img = np.zeros(shape, np.uint8)
    for _ in range(rng.integers(1, 7)):
        c = (int(rng.integers(-5, shape[1] + 5)), int(rng.integers(-5, shape[0] + 5)))
        cv2.circle(img, c, int(rng.integers(2, 25)), 1, int(rng.choice([-1, 2, 3])))
    return img.astype(bool)


@pytest.mark.parametrize("seed", range(12))
def test_morphology_and_instances_on_the_mask_window_equal_the_whole_frame(seed):
    """Both steps work on the mask's bounding box for speed; the answer must be the frame's."""
    import cv2

    from stages._morph import structuring_element
    from stages.morphology import _filter

    mask = _blobs(seed)
    for kw in ({}, {"kernel_size": 7, "kernel_shape": "ellipse", "iterations": 3, "min_pixels": 30,
                    "fill_holes": True, "min_bbox_area": 200}):
        full = _filter(mask.view(np.uint8), structuring_element(kw.get("kernel_size", 5), kw.get("kernel_shape", "rect")),
                       kw.get("iterations", 1), kw.get("min_pixels", 100), kw.get("fill_holes", False),
                       kw.get("min_bbox_area", 0))
        np.testing.assert_array_equal(morphological_filter(mask, **kw), full)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.view(np.uint8), connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= 20
    keep[0] = False
    ids = np.zeros(n, np.int32)
    ids[keep] = np.arange(1, keep.sum() + 1)
    np.testing.assert_array_equal(label_instances(mask, 20), ids[labels])


def test_morphology_and_instances_of_an_empty_mask():
    empty = np.zeros((30, 40), bool)
    assert not morphological_filter(empty).any()
    assert label_instances(empty).max() == 0 and label_instances(empty).dtype == np.int32
