import numpy as np
import pytest

from stages.sampling import ofs_step, sample_tfs


def test_even_is_centres_of_equal_parts():
    assert sample_tfs(50, 5).tolist() == [5, 15, 25, 35, 45]
    assert sample_tfs(6, 5).tolist() == [0, 1, 3, 4, 5]


@pytest.mark.parametrize("n", range(6, 60))
def test_even_never_repeats(n):
    idx = sample_tfs(n, 5)
    assert len(set(idx.tolist())) == 5 and idx.min() >= 0 and idx.max() < n


def test_random_is_seeded_distinct_and_sorted():
    a = sample_tfs(30, 5, method="random", seed=3)
    assert np.array_equal(a, sample_tfs(30, 5, method="random", seed=3))
    assert not np.array_equal(a, sample_tfs(30, 5, method="random", seed=4))
    assert len(set(a.tolist())) == 5 and np.all(np.diff(a) > 0)


def test_stride_matches_authors_slice():
    n = 60
    assert sample_tfs(n, 5, method="stride").tolist() == list(range(n))[2 : n - 2 : 10][:5]


def test_too_few_frames_is_an_error():
    with pytest.raises(ValueError, match="needs 5 queries"):
        sample_tfs(5, 5)
    with pytest.raises(ValueError, match="stride sampling"):
        sample_tfs(20, 5, method="stride")
    with pytest.raises(ValueError, match="unknown TFS method"):
        sample_tfs(20, 5, method="bogus")


def test_ofs_step():
    assert ofs_step(every=6) == 6
    assert ofs_step(fps=5, source_fps=30) == 6
    assert ofs_step(fps=60, source_fps=30) == 1
    with pytest.raises(ValueError, match="exactly one"):
        ofs_step(every=2, fps=3)
    with pytest.raises(ValueError, match="known frame rate"):
        ofs_step(fps=3)
    with pytest.raises(ValueError, match=">= 1"):
        ofs_step(every=0)
