"""The masked image metrics against reference implementations."""

import numpy as np
import pytest

from r2rdreamer.completion.metrics import masked_mse, psnr_from_sse, ssim_map

PAD = 5  # the 11-tap window's half width: borders differ only by the padding rule


def _pair(seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 256, (48, 64, 3)).astype(np.float64)
    smooth = (base + np.roll(base, 1, 0) + np.roll(base, 1, 1)) / 3  # some structure, not pure noise
    noisy = np.clip(smooth + rng.normal(0, 20, smooth.shape), 0, 255)
    return smooth.astype(np.uint8), noisy.astype(np.uint8)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_ssim_map_matches_scikit_image(seed):
    """Wang et al.'s SSIM (Gaussian window sigma 1.5, population covariance, data range 255),
    channel mean, as scikit-image computes it, to 1e-6 away from the 5-pixel border."""
    structural_similarity = pytest.importorskip("skimage.metrics").structural_similarity
    a, b = _pair(seed)
    _, ref = structural_similarity(a, b, gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
                                   data_range=255, channel_axis=2, full=True)
    ours = ssim_map(a, b)
    assert ours.shape == a.shape[:2]
    np.testing.assert_allclose(ours[PAD:-PAD, PAD:-PAD], ref.mean(axis=2)[PAD:-PAD, PAD:-PAD], atol=1e-6)
    assert 0.1 < ours.mean() < 0.95  # a pair in between: neither identical nor unrelated
    np.testing.assert_allclose(ssim_map(a, a), 1.0, atol=1e-9)


def test_masked_psnr_matches_the_definition():
    a, b = _pair(3)
    mask = np.zeros(a.shape[:2], bool)
    mask[10:30, 20:50] = True
    sse, n = masked_mse(a, b, mask)
    mse = np.mean((a[mask].astype(np.float64) - b[mask].astype(np.float64)) ** 2)
    assert n == mask.sum() * 3
    assert psnr_from_sse(sse, n) == pytest.approx(10 * np.log10(255 ** 2 / mse))
    assert psnr_from_sse(0.0, n) == float("inf")
