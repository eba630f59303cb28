"""A trained Diffusion Policy's sampler swapped at evaluation: the schedule it was trained on is
kept, the sampler and its step count change, DDIM is deterministic given its starting noise,
and ``policy eval --sampler`` records the one it used."""

import json

import pytest
import torch

from r2rdreamer.cli import main
from r2rdreamer.core.errors import InputError
from r2rdreamer.policy.sampler import Sampler, current_sampler, parse_sampler, per_trial_noise, set_sampler


@pytest.fixture(scope="module")
def run(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("sampler") / "run"
    assert main(["policy", "train", str(dataset), "--out", str(out), "--steps", "2"]) == 0
    return out


def _obs(policy, states: list[float]) -> dict:
    """A batch of observations, one row per value: that state everywhere, a grey image."""
    cfg, rows = policy.config, len(states)
    return {"observation.state": torch.tensor(states).view(rows, 1, 1).expand(rows, cfg.n_obs_steps, 8).contiguous(),
            "observation.images": torch.full((rows, cfg.n_obs_steps, 1, 3, 64, 64), 0.5)}


def _chunk(policy, pre, seed: int) -> torch.Tensor:
    """A sampled action chunk on a fixed observation, its noise drawn from ``seed``."""
    torch.manual_seed(seed)
    with torch.inference_mode():
        return policy.diffusion.generate_actions(_obs(policy, [0.0]))


def test_set_sampler_keeps_the_training_schedule(run):
    from r2rdreamer.policy.rollout import load_run

    policy, pre, _, _ = load_run(run)
    assert current_sampler(policy) == Sampler("DDIM", 10)
    betas = policy.diffusion.noise_scheduler.betas.clone()
    assert set_sampler(policy, Sampler("DDPM", 4)) == Sampler("DDPM", 4)
    scheduler = policy.diffusion.noise_scheduler
    assert type(scheduler).__name__ == "DDPMScheduler" and torch.equal(scheduler.betas, betas)
    assert scheduler.config.prediction_type == policy.config.prediction_type
    ddpm = _chunk(policy, pre, 0)
    assert not torch.equal(ddpm, _chunk(policy, pre, 1))  # fresh noise per step and per seed
    set_sampler(policy, Sampler("DDIM", 3))
    ddim = _chunk(policy, pre, 0)
    assert len(policy.diffusion.noise_scheduler.timesteps) == 3
    assert torch.equal(ddim, _chunk(policy, pre, 0)) and not torch.equal(ddim, ddpm)
    with pytest.raises(InputError, match="more than the 100 of the schedule"):
        set_sampler(policy, Sampler("DDIM", 101))


@pytest.mark.parametrize("sampler", [Sampler("DDPM", 5), Sampler("DDIM", 4)])
def test_per_trial_noise_keeps_each_row_to_its_own_generator(run, sampler):
    from r2rdreamer.policy.rollout import load_run

    policy = load_run(run)[0]
    set_sampler(policy, sampler)

    def sample(states, seeds):
        with per_trial_noise(policy, [torch.Generator().manual_seed(s) for s in seeds]), torch.inference_mode():
            return policy.diffusion.generate_actions(_obs(policy, states))

    alone = sample([0.3], [7])
    torch.manual_seed(7)  # a batch of one draws what lerobot's own sampling draws after that seed
    with torch.inference_mode():
        assert torch.equal(alone, policy.diffusion.generate_actions(_obs(policy, [0.3])))
    assert "conditional_sample" not in vars(policy.diffusion)  # the class's method again after the block
    block = sample([-0.5, 0.3, 0.1], [3, 7, 9])
    assert torch.allclose(block[1:2], alone, atol=1e-5)  # its neighbours in the block do not change its noise
    assert torch.allclose(block[0:1], sample([-0.5], [3]), atol=1e-5)
    assert not torch.allclose(block[1:2], sample([0.3], [8]), atol=1e-3)  # another seed, another chunk


def test_parse_sampler_and_refuse_other_policies():
    assert parse_sampler("ddim:10") == Sampler("DDIM", 10) and parse_sampler("DDPM:100").to_dict() == {
        "type": "DDPM", "steps": 100}
    for bad in ("DDIM", "DDIM:", "DDIM:-1", "DDIM:2.5", "heun:4", ":4"):
        with pytest.raises(InputError, match="KIND:STEPS"):
            parse_sampler(bad)
    with pytest.raises(InputError, match="only a Diffusion Policy has a denoising sampler"):
        set_sampler(object(), Sampler("DDIM", 2))  # pi0, say


def test_eval_with_another_sampler_records_it(run, tmp_path, capsys):
    argv = ["policy", "eval", str(run), "--trials", "1", "--max-steps", "8", "--videos", "0", "--sampler", "DDPM:3"]
    assert main(argv + ["--out", str(tmp_path / "a")]) == 0
    assert main(argv + ["--out", str(tmp_path / "b"), "--workers", "2", "--trials", "2"]) == 0
    a, b = (json.loads((tmp_path / k / "eval.json").read_text()) for k in "ab")
    assert a["sampler"] == b["sampler"] == {"type": "DDPM", "steps": 3}
    assert b["per_trial"][:1] == a["per_trial"]  # the worker processes sample with it too
    capsys.readouterr()
    assert main(["policy", "eval", str(run), "--sampler", "DDIM:500", "--out", str(tmp_path / "c")]) == 2
    assert "--sampler: 500 steps, more than the 100" in capsys.readouterr().err
    assert not (tmp_path / "c").exists()
