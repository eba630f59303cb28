"""A pretrained Wan folder (the 5B preset's loading path) and LoRA fine-tuning, on a tiny
diffusers-format folder written here with random weights: the same classes, files and calls
as Wan2.2-TI2V-5B-Diffusers, at a size that runs on a CPU in seconds."""

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from r2rdreamer.completion.base import CompletionContext
from r2rdreamer.completion.wan.backend import WanCompletion
from r2rdreamer.completion.wan.checkpoint import load
from r2rdreamer.completion.wan.lora import add_lora
from r2rdreamer.completion.wan.model import PRESETS
from r2rdreamer.completion.wan.sample import SamplerConfig
from r2rdreamer.completion.wan.train import TrainConfig, train
from r2rdreamer.core.errors import InputError
from r2rdreamer.projection.render import ControlFrame
from _helpers import sim_pairs

WORDS = ["<pad>", "</s>", "<unk>", "put", "the", "pot", "on", "stove", "food", "in"]


def _tokenizer():
    from tokenizers import Tokenizer, models, pre_tokenizers, processors
    from transformers import PreTrainedTokenizerFast

    tok = Tokenizer(models.WordLevel({w: i for i, w in enumerate(WORDS)}, unk_token="<unk>"))
    tok.pre_tokenizer = pre_tokenizers.Whitespace()
    tok.post_processor = processors.TemplateProcessing(single="$A </s>", special_tokens=[("</s>", 1)])
    return PreTrainedTokenizerFast(tokenizer_object=tok, pad_token="<pad>", eos_token="</s>", unk_token="<unk>")


@pytest.fixture(scope="module")
def wan_dir(tmp_path_factory):
    from diffusers import AutoencoderKLWan, WanTransformer3DModel
    from transformers import UMT5Config, UMT5EncoderModel

    root = tmp_path_factory.mktemp("wan") / "Wan-tiny-Diffusers"
    torch.manual_seed(0)
    WanTransformer3DModel(**PRESETS["tiny"].transformer, in_channels=16).save_pretrained(root / "transformer")
    AutoencoderKLWan(**PRESETS["tiny"].vae).save_pretrained(root / "vae")
    UMT5EncoderModel(UMT5Config(vocab_size=len(WORDS), d_model=32, d_kv=8, d_ff=64, num_layers=1, num_heads=4,
                                relative_attention_num_buckets=8)).save_pretrained(root / "text_encoder")
    _tokenizer().save_pretrained(root / "tokenizer")
    return root


@pytest.fixture(scope="module")
def pairs32(sim_demo, tmp_path_factory):
    return sim_pairs(sim_demo[0], tmp_path_factory.mktemp("pairs32"), "--num", "2", "--frames", "5", "--size",
                     "32x32")


def _inputs(seed=0):
    g = torch.Generator().manual_seed(seed)
    shape = (1, 16, 2, 4, 4)
    return torch.randn(shape, generator=g), torch.randn(shape, generator=g), torch.rand(1, 1, 2, 4, 4, generator=g)


def test_a_pretrained_folder_loads_with_a_control_branch_that_changes_nothing_yet(wan_dir):
    from diffusers import WanTransformer3DModel

    cm = load(wan_dir)
    assert cm.base == wan_dir.resolve() and cm.model.transformer.config.in_channels == 33
    text = cm.prompt(["put the pot on the stove", ""])
    assert text.shape == (2, 226, 32)
    assert text[0, 7:].abs().max() == 0 and text[0, :7].abs().sum() > 0  # 6 words + </s>, then zeros
    base = WanTransformer3DModel.from_pretrained(wan_dir / "transformer").eval()
    x, control, q = _inputs()
    tau = torch.tensor([0.3])
    with torch.no_grad():
        expected = -base(x, timestep=(1 - tau) * 1000, encoder_hidden_states=text[:1], return_dict=False)[0]
        got = cm.model.eval().velocity(x, control, q, tau, text[:1])
    torch.testing.assert_close(got, expected)


def test_lora_starts_as_the_identity_and_trains_only_adapters_and_the_control_branch(wan_dir, pairs32, tmp_path):
    cm = load(wan_dir)
    x, control, q = _inputs(1)
    text = cm.prompt(["put the food in the pot"])
    tau = torch.tensor([0.6])
    with torch.no_grad():
        before = cm.model.eval().velocity(x, control, q, tau, text)
        settings = add_lora(cm.model.transformer, rank=4)
        torch.testing.assert_close(cm.model.velocity(x, control, q, tau, text), before)
    assert settings == {"rank": 4, "alpha": 4.0, "targets": ["to_q", "to_k", "to_v", "to_out.0"]}

    run = tmp_path / "run"
    trained = train(TrainConfig(pairs=str(pairs32), out=str(run), preset=None, init=str(wan_dir), trainable="lora",
                                lora_rank=4, steps=2, batch=1, lr=1e-2, save_every=2), log=lambda *_: None)
    saved = load_file(run / "checkpoint" / "weights.safetensors")
    assert saved and all("lora_" in k or "patch_embedding" in k for k in saved)
    assert any("lora_B" in k and v.abs().max() > 0 for k, v in saved.items())  # the adapters moved
    frozen = {k: v for k, v in trained.model.transformer.state_dict().items() if "base_layer" in k}
    base = load(wan_dir).model.transformer.state_dict()
    for key, value in frozen.items():  # the pretrained weights did not
        torch.testing.assert_close(value, base[key.replace(".base_layer", "")])

    again = load(run / "checkpoint")
    assert again.lora == trained.lora and again.step == 2 and again.trainable == "lora"
    with torch.no_grad():
        torch.testing.assert_close(again.model.eval().velocity(x, control, q, tau, text),
                                   trained.model.eval().velocity(x, control, q, tau, text))

    holes = np.eye(32, dtype=bool)
    frames = [ControlFrame(rgb=np.where(holes[..., None], 0, np.full((32, 32, 3), 90)).astype(np.uint8), unmasked=np.full((32, 32, 3), 90,
                           np.uint8), holes=holes, depth=np.ones((32, 32), np.float32),
                           label=np.zeros((32, 32), np.int16)) for _ in range(7)]
    wan = WanCompletion(run / "checkpoint", SamplerConfig(steps=2), chunk=5, feather=0)
    out = list(wan.complete(iter(frames), CompletionContext(prompt="put the pot on the stove", seed=3)))
    assert len(out) == 7 and out[0].shape == (32, 32, 3)
    assert all((f[~holes] == 90).all() for f in out)  # known pixels kept exactly (feather 0)


def test_bad_pretrained_folders_are_named(wan_dir, tmp_path):
    (tmp_path / "half" / "transformer").mkdir(parents=True)
    (tmp_path / "half" / "transformer" / "config.json").write_bytes((wan_dir / "transformer" / "config.json").read_bytes())
    with pytest.raises(InputError, match="missing vae/, text_encoder/, tokenizer/"):
        load(tmp_path / "half")
    with pytest.raises(InputError, match="nor a diffusers-format Wan folder"):
        load(tmp_path)
