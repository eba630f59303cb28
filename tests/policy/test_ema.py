"""The weight average the policy is saved as (``ema``)."""

import pytest
import torch

from r2rdreamer.policy.config import PolicyTrainConfig
from r2rdreamer.policy.ema import WeightAverage, ema_decay


def test_the_decay_warms_up_like_diffusion_policys_and_is_capped():
    assert ema_decay(1, 0.9999) == pytest.approx(1 - 2 ** -0.75)
    assert ema_decay(1000, 0.9999) == pytest.approx(1 - 1001 ** -0.75)
    assert ema_decay(10 ** 9, 0.99) == 0.99
    assert [ema_decay(s, 0.9999) for s in (1, 10, 100)] == sorted(ema_decay(s, 0.9999) for s in (1, 10, 100))


def test_the_average_folds_each_step_in_with_its_decay_and_loads_back():
    model = torch.nn.Linear(3, 2)
    start = model.weight.detach().clone()
    avg = WeightAverage(model, max_decay=0.5)
    with torch.no_grad():
        model.weight.fill_(1.0)
    d1 = avg.update(model)
    with torch.no_grad():
        model.weight.fill_(3.0)
    d2 = avg.update(model)
    expected = (start * d1 + (1 - d1) * 1.0) * d2 + (1 - d2) * 3.0
    avg.copy_to(model)
    torch.testing.assert_close(model.weight, expected)
    assert d1 == pytest.approx(1 - 2 ** -0.75) and d2 == 0.5  # capped at max_decay


def test_the_average_is_applied_for_a_block_and_the_own_weights_come_back():
    model = torch.nn.Linear(3, 2)
    avg = WeightAverage(model, max_decay=0.5)
    with torch.no_grad():
        model.weight.fill_(2.0)
    avg.update(model)
    own = model.weight.detach().clone()
    with avg.applied(model) as m:
        torch.testing.assert_close(m.weight, avg.shadow[avg.names.index("weight")])
        assert not torch.equal(m.weight, own)
    torch.testing.assert_close(model.weight, own)
    with pytest.raises(RuntimeError, match="inside"):
        with avg.applied(model):
            raise RuntimeError("inside")
    torch.testing.assert_close(model.weight, own)  # back after an error too


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="ema"):
        PolicyTrainConfig(ema=1.0)
    with pytest.raises(ValueError, match="lr_schedule"):
        PolicyTrainConfig(lr_schedule="linear")
