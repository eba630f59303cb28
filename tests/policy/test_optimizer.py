"""Diffusion Policy's optimiser: AdamW on PyTorch's fused kernel, the same update as the
per-tensor loop up to rounding."""

import torch

from r2rdreamer.policy.models import adamw


def test_fused_adamw_makes_the_update_of_the_plain_loop():
    def model() -> torch.nn.Module:
        return torch.nn.Sequential(torch.nn.Conv2d(3, 8, 3), torch.nn.Flatten(), torch.nn.Linear(288, 4))

    torch.manual_seed(0)
    a, b = model(), model()
    b.load_state_dict(a.state_dict())
    start = [p.detach().clone() for p in a.parameters()]
    settings = dict(lr=1e-3, betas=(0.95, 0.999), weight_decay=1e-6)
    fused, loop = adamw(a.parameters(), **settings), torch.optim.AdamW(b.parameters(), foreach=False, **settings)
    assert fused.defaults["fused"] and not loop.defaults["fused"]
    for step in range(5):
        x = torch.randn(4, 3, 8, 8, generator=torch.Generator().manual_seed(step))
        for model, opt in ((a, fused), (b, loop)):
            opt.zero_grad()
            model(x).square().mean().backward()
            opt.step()
    moved = [(pa - pb).abs().max().item() for pa, pb in zip(a.parameters(), b.parameters())]
    assert max(moved) < 1e-6, moved
    assert min((p - s).abs().max().item() for p, s in zip(a.parameters(), start)) > 1e-4  # it did update


def test_parameters_the_fused_kernel_does_not_take_get_the_plain_optimiser():
    p = torch.nn.Parameter(torch.zeros(3, dtype=torch.complex128))
    opt = adamw([p], lr=1e-3)
    assert not opt.defaults["fused"]
    p.grad = torch.ones_like(p)
    opt.step()  # the fused kernel would raise here
    assert p.abs().max() > 0
