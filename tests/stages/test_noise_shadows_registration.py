import cv2
import numpy as np
import pytest

from stages.registration import IDENTITY, Registration, apply_motion, estimate_motion, mask_to_frame, motion_size
from stages.shadows import shadow_mask
from stages.threshold import adaptive_binary_difference, noise_level


def test_noise_level_is_robust_to_a_passing_object(rng):
    frames = np.clip(100 + rng.normal(0, 4, (25, 20, 20)), 0, 255).astype(np.uint8)
    frames[3:6, 5:10, 5:10] = 250  # an object covers these pixels in 3 of 25 frames
    sigma, median = noise_level(frames, return_median=True)
    assert sigma.dtype == np.float32 and sigma.shape == (20, 20)
    assert 2.5 < np.median(sigma) < 5.5  # ~ the sensor noise, 4
    assert sigma[5:10, 5:10].max() < 8  # the object does not raise the noise level
    assert abs(int(median[7, 7]) - 100) <= 3


def test_noise_level_flags_a_flickering_pixel_and_keeps_channels(rng):
    frames = np.full((10, 4, 4, 3), 80, np.uint8)
    frames[::2, 0, 0, 1] = 160  # green flickers at one pixel
    per = noise_level(frames, per_channel=True)
    assert per.shape == (4, 4, 3) and per[0, 0, 1] > 50 and per[0, 0, 0] == 0
    assert noise_level(frames)[0, 0] == per[0, 0, 1]
    with pytest.raises(ValueError, match="at least 3"):
        noise_level(frames[:2])


@pytest.mark.parametrize("n", [3, 4, 9, 24, 25])
def test_noise_level_equals_numpys_median_and_mad(rng, n):
    """The sorting network in integers gives numpy's float median and MAD exactly, odd or even n."""
    frames = rng.integers(0, 256, (n, 30, 20, 3)).astype(np.uint8)
    frames[:, :5] = frames[:1, :5]  # still pixels: MAD 0
    ref = frames.astype(np.float64)
    med = np.median(ref, axis=0)
    mad = np.median(np.abs(ref - med), axis=0)
    sigma, median = noise_level(frames, per_channel=True, return_median=True, band_rows=7)
    np.testing.assert_allclose(sigma, 1.4826 * mad, rtol=1e-6)
    np.testing.assert_array_equal(median, np.round(med))
    np.testing.assert_allclose(noise_level(frames, band_rows=7), 1.4826 * mad.max(axis=2), rtol=1e-6)


def test_clipped_noise_level_ignores_traffic_and_keeps_a_swaying_tree(rng):
    road = np.clip(100 + rng.normal(0, 4, (25, 40, 40)), 0, 255)
    traffic = rng.random((25, 40, 40)) < 0.35  # cars cover a pixel in 35 % of the frames
    road[traffic] = rng.uniform(0, 255, traffic.sum())
    tree = np.clip(100 + rng.normal(0, 25, (25, 40, 40)), 0, 255)
    frames = np.concatenate([road, tree], axis=2).astype(np.uint8)
    plain = noise_level(frames)
    clipped = noise_level(frames, clip=3.0)
    assert np.median(plain[:, :40]) > 6.5  # the MAD grows with the traffic
    assert 3.0 < np.median(clipped[:, :40]) < 5.0  # clipped: about the sensor noise, 4
    assert np.median(clipped[:, 40:]) > 0.9 * np.median(plain[:, 40:]) > 18  # the tree keeps its spread
    with pytest.raises(ValueError, match="clip"):
        noise_level(frames, clip=-1.0)


def test_adaptive_threshold_per_pixel_and_channel():
    adf = np.array([[20, 20, 5]], np.uint8)
    noise = np.array([[2.0, 10.0, 0.0]], np.float32)
    assert adaptive_binary_difference(adf, noise, 3.0, 12).tolist() == [[True, False, False]]
    colour = np.zeros((1, 1, 3), np.uint8)
    colour[0, 0, 2] = 40
    assert adaptive_binary_difference(colour, np.full((1, 1, 3), 5, np.float32), 3.0, 12).tolist() == [[True]]
    with pytest.raises(ValueError, match="shape"):
        adaptive_binary_difference(adf, noise[:, :2])


def textured(rng, h=120, w=160):
    import cv2

    base = cv2.GaussianBlur(rng.normal(0, 1, (h, w)).astype(np.float32), (0, 0), 2)
    img = np.clip(120 + 60 * base[..., None] * np.array([1.0, 0.8, 0.6]), 0, 255)
    return img.astype(np.uint8)


def test_shadow_is_darker_background_and_an_object_is_not(rng):
    bg = textured(rng)
    query = bg.copy()
    query[10:40, 10:60] = (bg[10:40, 10:60] * 0.6).astype(np.uint8)  # a cast shadow
    query[60:100, 80:140] = (30, 160, 40)  # a green object
    sh = shadow_mask(query, bg)
    assert sh[15:35, 15:55].mean() > 0.9
    assert sh[60:100, 80:140].mean() < 0.05
    assert not sh[100:, :60].any()  # unchanged background is no shadow (ratio 1)
    with pytest.raises(ValueError, match="min_ratio"):
        shadow_mask(query, bg, min_ratio=0.9, max_ratio=0.5)


def test_registration_recovers_the_camera_motion_despite_a_moving_object(rng):
    import cv2

    ref = cv2.cvtColor(textured(rng, 240, 320), cv2.COLOR_RGB2GRAY)
    true = np.float32([[1, 0, 4.0], [0, 1, -3.0]])
    frame = apply_motion(ref, true)
    frame[100:180, 50:200] = 255 - frame[100:180, 50:200]  # a large object in the frame only
    m = estimate_motion(ref, frame)
    back = apply_motion(frame, m)
    assert np.allclose(m[:, 2], [-4.0, 3.0], atol=0.3) and np.allclose(m[:, :2], np.eye(2), atol=0.01)
    assert np.abs(back[20:80, 20:300].astype(int) - ref[20:80, 20:300]).mean() < 3
    assert motion_size(IDENTITY, 240, 320) == 0
    flat = np.full((64, 64), 128, np.uint8)
    assert np.array_equal(estimate_motion(flat, flat), IDENTITY)  # nothing to match: no motion


def test_a_mask_found_on_the_registered_frame_goes_back_onto_the_frame():
    frame_mask = np.zeros((60, 80), bool)
    frame_mask[20:30, 30:45] = True  # an object where the shaken frame shows it
    m = np.float32([[1, 0, 3], [0, 1, -2]])  # the frame's motion onto the reference
    registered = apply_motion(frame_mask.astype(np.uint8) * 255, m) > 127
    assert registered[18:28, 33:48].all()  # moved by (3, -2) onto the reference
    np.testing.assert_array_equal(mask_to_frame(registered, m), frame_mask)


def test_registration_object_gives_estimate_motions_answer(rng):
    ref = (rng.random((120, 160)) * 255).astype(np.uint8)
    ref = cv2.GaussianBlur(ref, (5, 5), 1.0)
    frame = apply_motion(ref, np.float32([[1, 0, -2.0], [0, 1, 1.0]]))
    np.testing.assert_allclose(Registration(ref).motion(frame), estimate_motion(ref, frame))


def test_mutual_matches_are_the_brute_force_mutual_nearest_neighbours_within_the_window(rng):
    from stages.registration import _mutual_matches

    for _ in range(30):
        na, nb = (int(v) for v in rng.integers(0, 50, 2))
        pa, pb = (rng.uniform(0, 100, (n, 2)).astype(np.float32) for n in (na, nb))
        da, db = (rng.integers(0, 256, (n, 32), dtype=np.uint8) for n in (na, nb))
        radius = float(rng.uniform(3, 40))
        bits = np.unpackbits(da[:, None, :] ^ db[None, :, :], axis=2).sum(axis=2)  # Hamming, every pair
        near = (np.abs(pa[:, None] - pb[None]) < radius).all(axis=2)
        dist = np.where(near, bits, 10**6)
        expected = {(i, int(dist[i].argmin())) for i in range(na) if nb and near[i].any()
                    and int(dist[:, dist[i].argmin()].argmin()) == i}
        got = set(zip(*(v.tolist() for v in _mutual_matches(pa, da, pb, db, radius))))
        assert got == expected


def test_registration_searches_only_within_max_shift(rng):
    ref = cv2.cvtColor(textured(rng, 240, 320), cv2.COLOR_RGB2GRAY)
    # the frames move by (6, -5) and (30, 0); their motion onto the reference is the opposite
    near = apply_motion(ref, np.float32([[1, 0, 6.0], [0, 1, -5.0]]))  # within 5 % of 320 = 16 px
    assert np.allclose(estimate_motion(ref, near)[:, 2], [-6.0, 5.0], atol=0.3)
    far = apply_motion(ref, np.float32([[1, 0, 30.0], [0, 1, 0.0]]))  # beyond it: not searched
    assert np.array_equal(estimate_motion(ref, far), IDENTITY)
    assert Registration(ref).estimate(far) is None and Registration(ref).estimate(near) is not None
    assert np.allclose(estimate_motion(ref, far, max_shift=0.15)[:, 2], [-30.0, 0.0], atol=0.3)
    assert np.allclose(estimate_motion(ref, far, max_shift=0)[:, 2], [-30.0, 0.0], atol=0.3)  # every pair
    with pytest.raises(ValueError, match="max_shift"):
        Registration(ref, max_shift=2.0)


def test_max_level_keeps_a_pixel_that_objects_cover_most_of_the_time_able_to_be_dynamic(rng):
    from stages.threshold import exceeds, noise_threshold
    from stages.voting import vote_count, voted_mask

    # a queue: objects of any colour cover the pixels in 70 % of 40 frames, the road (100) shows in the rest
    n = 40
    frames = np.full((n, 6, 6), 100, np.uint8)
    covered = rng.random(n) < 0.7
    frames[covered] = rng.integers(0, 256, (int(covered.sum()), 1, 1), dtype=np.uint8)
    frames = np.clip(frames + rng.normal(0, 2, frames.shape), 0, 255).astype(np.uint8)
    noise = noise_level(frames, clip=3.0)
    query = np.full((6, 6), 235, np.uint8)  # a bright object on the queue in the query frame

    def voted(max_level):
        limit = noise_threshold(noise, 4.0, 12.0, max_level)
        count, k = vote_count(exceeds(cv2.absdiff(query, f), limit) for f in frames)
        return limit, voted_mask(count, k, 0.65)

    blind, without_cap = voted(255.0)
    # 4 x the objects' spread: above any difference the bright object makes, so never dynamic
    assert (blind > 200).all() and not without_cap.any()
    capped, with_cap = voted(64.0)
    assert (capped == 64).all() and with_cap.all()
    quiet = np.clip(100 + rng.normal(0, 2, (n, 6, 6)), 0, 255).astype(np.uint8)
    assert (noise_threshold(noise_level(quiet), 4.0, 12.0, 64.0) == 12).all()  # a still road is not touched
    with pytest.raises(ValueError, match="min_level <= max_level"):
        noise_threshold(noise, 4.0, 30.0, 20.0)


def test_shadow_mask_equals_its_formula_on_interleaved_pixels(rng):
    from stages.shadows import _local_correlation

    background = rng.integers(0, 256, (90, 120, 3), dtype=np.uint8)
    shade = rng.uniform(0.3, 1.0, (90, 120, 1))
    query = np.clip(background * shade + rng.normal(0, 3, background.shape), 0, 255).astype(np.uint8)
    q, b = query.astype(np.float32), background.astype(np.float32)
    sq, sb = q.sum(axis=2) + 1.0, b.sum(axis=2) + 1.0
    ratio = sq / sb
    chroma = np.abs(q / sq[..., None] - b / sb[..., None]).sum(axis=2)
    texture = _local_correlation(sq, sb, 7)
    expected = (ratio >= 0.4) & (ratio <= 0.9) & (chroma < 0.1) & (texture >= 0.3)
    assert 0.05 < expected.mean() < 0.95
    np.testing.assert_array_equal(shadow_mask(query, background), expected)
