"""Training-time noise on the normalised proprioceptive state (``PolicyTrainConfig.state_noise``)."""

import pytest
import torch

from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.train import STATE_KEY, noisy_state


def batch() -> dict:
    return {STATE_KEY: torch.zeros(4, 2, 8), "observation.images.front": torch.ones(4, 2, 3, 8, 8),
            "action": torch.zeros(4, 16, 7)}


def test_noise_lands_on_the_state_only_with_the_given_spread():
    torch.manual_seed(0)
    b = batch()
    out = noisy_state(b, 0.1)
    assert out[STATE_KEY].std().item() == pytest.approx(0.1, rel=0.25)
    assert out["observation.images.front"] is b["observation.images.front"] and out["action"] is b["action"]
    assert (b[STATE_KEY] == 0).all()  # the caller's batch is left as it was


def test_no_noise_returns_the_batch_and_draws_nothing():
    b = batch()
    torch.manual_seed(1)
    before = torch.get_rng_state()
    assert noisy_state(b, 0.0) is b
    assert torch.equal(torch.get_rng_state(), before)


def test_the_same_seed_draws_the_same_noise():
    torch.manual_seed(3)
    a = noisy_state(batch(), 0.2)[STATE_KEY]
    torch.manual_seed(3)
    assert torch.equal(a, noisy_state(batch(), 0.2)[STATE_KEY])


@pytest.mark.parametrize("bad", [-0.1, float("nan")])
def test_a_negative_or_nan_noise_is_refused(bad):
    with pytest.raises(ValueError, match="state_noise"):
        PolicyTrainConfig(state_noise=bad)
