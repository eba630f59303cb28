"""``policy train``'s ``image_crop`` and ``image_resize``: the policy sees one window of the
camera's images at one size, in training and wherever the run is loaded (lerobot's crop-resize
step saved first in its preprocessor)."""

import json

import pytest
import torch

from r2rdreamer.cli import main
from r2rdreamer.policy.config import PolicyTrainConfig

WINDOW = [8, 4, 40, 56]  # top, left, height, width of the 64x64 images


def test_a_cropped_policy_sees_only_its_window_in_training_and_evaluation(dataset, tmp_path):
    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.train import train_policy

    config = PolicyTrainConfig(steps=2, image_crop=WINDOW, overrides={"down_dims": [16, 32, 64]})
    run = train_policy(dataset, tmp_path / "run", config, log=lambda line: None)
    meta = json.loads((run / "run.json").read_text())
    assert meta["image_hw"] == [64, 64] and meta["config"]["image_crop"] == WINDOW  # the camera renders 64x64
    policy, pre, _, _ = load_run(run)
    key = meta["camera_key"]
    assert tuple(policy.config.input_features[key].shape) == (3, 40, 56)
    assert tuple(policy.config.crop_shape) == (36, 48)  # the random crop is 0.9 of the window

    def seen(image: torch.Tensor) -> torch.Tensor:
        return pre({key: image, "observation.state": torch.zeros(1, 8), "task": ["t"]})[key]

    image = torch.rand(1, 3, 64, 64, generator=torch.Generator().manual_seed(0))
    base = seen(image.clone())
    assert tuple(base.shape) == (1, 3, 40, 56)
    outside, inside = image.clone(), image.clone()
    outside[..., 0:8, :] = 0.0  # the rows above the window
    outside[..., :, 60:] = 1.0  # the columns right of it
    inside[..., 8, 4] = 1.0 - inside[..., 8, 4]  # its top-left pixel
    assert torch.equal(seen(outside), base)
    changed = (seen(inside) != base).any(dim=1)[0]
    assert changed[0, 0] and int(changed.sum()) == 1
    assert main(["policy", "eval", str(run), "--trials", "1", "--max-steps", "4", "--videos", "0"]) == 0


def test_a_resized_policy_sees_its_window_at_its_size(dataset, tmp_path):
    import torchvision.transforms.functional as F

    from r2rdreamer.policy.rollout import load_run
    from r2rdreamer.policy.train import train_policy

    config = PolicyTrainConfig(steps=2, image_crop=WINDOW, image_resize=[20, 28], encoder_stages=2,
                               overrides={"down_dims": [16, 32, 64]})
    run = train_policy(dataset, tmp_path / "run", config, log=lambda line: None)
    meta = json.loads((run / "run.json").read_text())
    assert meta["image_hw"] == [64, 64] and meta["config"]["image_resize"] == [20, 28]
    policy, pre, _, _ = load_run(run)
    key = meta["camera_key"]
    assert tuple(policy.config.input_features[key].shape) == (3, 40, 56)  # the window reaches the encoder
    assert tuple(policy.config.resize_shape) == (20, 28)
    assert tuple(policy.config.crop_shape) == (18, 25)  # the random crop is 0.9 of the resized image
    encoder = policy.diffusion.rgb_encoder
    encoder = encoder[0] if isinstance(encoder, torch.nn.ModuleList) else encoder
    window = torch.rand(2, 3, 40, 56, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        seen = encoder(window)
        resize, encoder.resize = encoder.resize, None
        by_hand = encoder(F.resize(window, [20, 28], antialias=True))
        encoder.resize = resize
    assert torch.allclose(seen, by_hand, atol=1e-6)  # resized with antialiasing before the crop and ResNet
    assert main(["policy", "eval", str(run), "--trials", "1", "--max-steps", "4", "--videos", "0"]) == 0


@pytest.mark.parametrize("setting, message", [
    ("image_crop: [0, 0, 65, 64]", "reaches outside the camera's 64x64 images"),
    ("image_crop: [10, 10, 16, 60]", "reaches outside the camera's 64x64 images"),
    ("image_crop: [0, 0, 32]", "must have 4 entries"),
    ("image_crop: [0, 0, 32.5, 32]", "must be a number (integer)"),
    ("image_crop: [-1, 0, 32, 32]", "top, left >= 0"),
    ("image_crop: [0, 0, 8, 32]", "at least 16 pixels"),
    ("image_resize: [8, 32]", "at least 16 pixels"),
    ("image_resize: [32]", "must have 2 entries"),
    ("image_resize: [32, 32.5]", "must be a number (integer)"),
    ("image_resize: [32, 32]\npreset: pi0", "resizes its images itself"),
])
def test_bad_views_exit_2_naming_the_field(dataset, tmp_path, capsys, setting, message):
    bad = tmp_path / "bad.yaml"
    bad.write_text(setting if "preset" in setting else f"preset: cpu\n{setting}\n")
    assert main(["policy", "train", str(dataset), "--out", str(tmp_path / "r"), "--config", str(bad)]) == 2
    err = capsys.readouterr().err
    assert message in err and setting.split(":")[0] in err and err.count("\n") == 1, err
    assert not (tmp_path / "r").exists()
