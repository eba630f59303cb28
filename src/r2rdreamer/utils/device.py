"""The one device picker of every torch model in the package (policy, completion, perception)."""

from __future__ import annotations

from r2rdreamer.core.errors import InputError


def pick_device(device: str = "auto", field: str = "--device") -> str:
    """``auto``: ``cuda`` when a CUDA device is present, else ``cpu``; ``cpu``, ``cuda`` and
    ``cuda:N`` are returned as given. A CUDA device that is not there is refused (exit 2)
    naming ``field``, instead of failing later inside the model."""
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if device == "cpu":
        return device
    if device == "cuda" or device.startswith("cuda:"):
        if not torch.cuda.is_available():
            raise InputError(f"asks for {device!r}, but this machine has no CUDA device (use auto or cpu)", field)
        return device
    raise InputError(f"must be auto, cpu, cuda or cuda:N, got {device!r}", field)


def default_dtype(device: str):
    """bfloat16 on CUDA (the weights' training precision), float32 on the CPU: chosen from the
    device the model runs on, not from whether CUDA happens to be installed."""
    import torch

    return torch.bfloat16 if str(device).startswith("cuda") else torch.float32
