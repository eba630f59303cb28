import numpy as np

from r2rdreamer.sim.noise import DepthNoise


def test_depth_noise_grows_with_depth_and_drops_edges_and_dark_pixels():
    depth = np.full((200, 200), 0.5, np.float32)
    depth[:, 100:] = 2.0  # a discontinuity at column 100
    rgb = np.full((200, 200, 3), 200, np.uint8)
    rgb[:20] = 10  # a dark band
    noise = DepthNoise()
    out = noise.apply(depth, rgb, np.random.default_rng(0))
    near, far = out[20:, 10:90], out[20:, 110:190]
    near, far = near[near > 0] - 0.5, far[far > 0] - 2.0
    assert 3.0 < far.std() / near.std() < 30.0  # sigma ~ depth^2: 16x in theory
    assert (out[20:, 99:101] == 0).mean() > 0.3  # discontinuity pixels drop out
    assert (out[:20] == 0).mean() > 0.3 and (out[20:, 10:90] == 0).mean() < 0.01
    np.testing.assert_array_equal(out, noise.apply(depth, rgb, np.random.default_rng(0)))
    assert (noise.apply(np.zeros_like(depth), rgb, np.random.default_rng(1)) == 0).all()  # invalid stays invalid
