"""Shortcuts inside the tasks give the answers of the plain computation."""

import numpy as np

from pipeline.tasks import _suppress_shadows
from stages.shadows import shadow_mask


def test_shadow_suppression_on_the_voted_box_equals_the_whole_frame():
    rng = np.random.default_rng(3)
    background = rng.integers(60, 200, (90, 120, 3)).astype(np.uint8)
    query = background.copy()
    query[20:50, 30:70] = (background[20:50, 30:70] * 0.6).astype(np.uint8)  # a shadow
    query[40:60, 60:90] = rng.integers(0, 255, (20, 30, 3))  # an object
    voted = np.zeros((90, 120), bool)
    voted[18:62, 28:92] = True
    voted[0:5, 0:8] = True  # a part on the frame's corner
    kwargs = {"min_ratio": 0.4, "max_ratio": 0.9, "max_chroma": 0.1, "min_correlation": 0.3, "window": 7}
    expected = voted & ~shadow_mask(query, background, **kwargs)
    out = voted.copy()
    _suppress_shadows(out, query, background, kwargs)
    assert expected.sum() < voted.sum()  # the shadow is found
    np.testing.assert_array_equal(out, expected)
    empty = np.zeros_like(voted)
    _suppress_shadows(empty, query, background, kwargs)
    assert not empty.any()
