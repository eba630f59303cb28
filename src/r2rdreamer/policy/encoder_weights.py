"""Image-encoder weights on their own: save one Diffusion Policy image encoder, start a policy's
encoders from it (``policy train``'s ``encoder_weights``).

A trained encoder (``benchmarks/localisation_probe.py --save-encoder``) is written as a
safetensors file of one lerobot ``DiffusionRgbEncoder``'s state dict (``backbone.*``, ``pool.*``),
tagged with ``FORMAT`` and its residual stage count. A trained run (a ``policy train`` folder) is
read as its first camera's encoder, so a policy can start from another policy's encoder. Diffusion Policy's pretrained backbones are torchvision downloads, and
torchvision's ImageNet weights use batch norm where this policy's encoder uses group norm; a file
of this encoder's own layout is what it can start from.

The spatial soft-argmax's coordinate grid (``pool.pos_grid``) is not learned: it is fixed by the
feature map's size, so it is neither saved nor loaded, and an encoder trained on another crop of
the same images fits.
"""

from __future__ import annotations

from pathlib import Path

import torch

from r2rdreamer.policy.encoder import encoder_stages, encoders

FORMAT = "r2rdreamer.rgb_encoder"  # the safetensors metadata tag of an encoder weights file
GRID = "pool.pos_grid"  # the soft-argmax's coordinate grid: set by the feature map's size, not learned


def learned_state(encoder: torch.nn.Module) -> dict[str, torch.Tensor]:
    """An encoder's state dict without the coordinate grid, on CPU."""
    return {k: v.detach().cpu().contiguous() for k, v in encoder.state_dict().items() if k != GRID}


def save_encoder(encoder: torch.nn.Module, path: str | Path) -> None:
    """Write one ``DiffusionRgbEncoder``'s learned weights to the safetensors file ``path``,
    tagged with ``FORMAT`` and its stage count (written whole: a ``.partial`` file, then renamed)."""
    from safetensors.torch import save_file

    path = Path(path)
    tmp = path.with_name(f".{path.name}.partial")
    save_file(learned_state(encoder), str(tmp), metadata={"format": FORMAT, "stages": str(encoder_stages(encoder))})
    tmp.replace(path)


def read_encoder(path: str | Path) -> tuple[dict[str, torch.Tensor], int]:
    """The weights and the stage count of an encoder file, or of a trained Diffusion Policy run's
    (a ``policy train`` folder) first image encoder.

    Raises:
        ValueError: no such file, not safetensors, not tagged as an encoder's weights, or a folder
            that is not a Diffusion Policy run.
    """
    from safetensors import SafetensorError, safe_open

    path = Path(path)
    if path.is_dir():
        return _run_encoder(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
            state = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError) as err:
        raise ValueError(f"{path}: not a safetensors file ({err})") from None
    if meta.get("format") != FORMAT or not meta.get("stages", "").isdigit():
        raise ValueError(f"{path}: not an image encoder's weights (no {FORMAT!r} tag); write one with "
                         "benchmarks/localisation_probe.py --save-encoder or r2rdreamer.policy.encoder_weights.save_encoder")
    return state, int(meta["stages"])


def load_encoder_weights(policy, path: str | Path) -> None:
    """Start every image encoder of a lerobot ``DiffusionPolicy`` (one, or one per camera) from
    the encoder file ``path``, in place. Every learned tensor must match in name and shape; the
    coordinate grid stays the policy's own.

    Raises:
        ValueError: a bad file, another stage count, or the first tensor that does not fit.
    """
    state, stages = read_encoder(path)
    for enc in encoders(policy):
        have = encoder_stages(enc)
        if stages != have:
            raise ValueError(f"{path}: the weights are of an encoder of {stages} residual stages, this policy's "
                             f"keeps {have} (encoder_stages: {stages if stages < 4 else 'null'})")
        current = enc.state_dict()
        own = {k: v for k, v in current.items() if k != GRID}
        missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
        if missing or extra:
            first = f"missing {missing[0]}" if missing else f"unexpected {extra[0]}"
            raise ValueError(f"{path}: not this policy's encoder: {first} "
                             f"({len(missing)} missing, {len(extra)} unexpected)")
        for k, v in own.items():
            if v.shape != state[k].shape:
                raise ValueError(f"{path}: {k} is {tuple(state[k].shape)}, this policy's is {tuple(v.shape)}")
        grid = {GRID: current[GRID]} if GRID in current else {}
        enc.load_state_dict({**state, **grid}, strict=True)


def _run_encoder(run: Path) -> tuple[dict[str, torch.Tensor], int]:
    """The first image encoder of a ``policy train`` run's saved policy."""
    from r2rdreamer.policy.encoder import load_diffusion

    folder = run / "policy"
    if not (folder / "model.safetensors").is_file() or not (folder / "config.json").is_file():
        raise ValueError(f"{run}: a folder, but not a policy train run (no policy/model.safetensors)")
    if _policy_type(folder / "config.json") != "diffusion":
        raise ValueError(f"{run}: not a Diffusion Policy run; only its image encoder can be taken")
    enc = encoders(load_diffusion(folder))[0]
    return learned_state(enc), encoder_stages(enc)


def _policy_type(config: Path) -> str | None:
    import json

    try:
        return json.loads(config.read_text()).get("type")
    except (OSError, ValueError):
        return None
