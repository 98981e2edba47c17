"""Forward dynamics: prefix-LM mask, KV-cached decoding, save/load, overfit, bad input, commands."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image
from tiny_model import QUIET, TINY_FORWARD, data_args

from amplify_wm.cli import main
from amplify_wm.data import keys
from amplify_wm.models.forward import (
    CODES,
    TEXT_EMB,
    ConditioningConfig,
    ForwardConfig,
    ForwardModel,
    RegressorConfig,
    TrackRegressor,
    prefix_lm_mask,
)
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig, load_tokenizer
from amplify_wm.planning import load_rgb
from amplify_wm.pretrained import CheckpointError, fingerprint

CONFIGS = Path(__file__).parents[1] / "configs"
COND = ConditioningConfig(vision_weights="none", vision_input_size=64)  # 2 x 2 tokens: fast


def tiny_forward(**kw) -> ForwardModel:
    """Code inputs default to the reference's: a (random here) table of the tokenizer's code vectors."""
    torch.manual_seed(0)
    cfg = ForwardConfig(
        cond=COND, codebook_size=1920, code_length=15, hidden=32, layers=2, heads=2, dropout=0.0, code_dim=24
    )
    model = ForwardModel(ForwardConfig(**{**cfg.__dict__, **kw}))
    if model.config.code_inputs == "tokenizer":
        model.set_code_table(torch.randn(1920, model.config.code_dim))
    return model.eval()


def batch(b=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    return {
        keys.IMAGES: torch.randint(0, 256, (b, 1, 128, 128, 3), dtype=torch.uint8, generator=g),
        TEXT_EMB: torch.randn(b, 384, generator=g),
        CODES: torch.randint(0, 1920, (b, 15), generator=g),
    }


def test_code_inputs_are_the_frozen_tokenizers_code_vectors():
    torch.manual_seed(0)
    tok = MotionTokenizer(TokenizerConfig(num_points=12, hidden=24, heads=2, dropout=0.0)).eval()
    model = tiny_forward()
    model.set_code_table(tok.code_table())
    codes = torch.tensor([[0, 5, 1919]])
    # indices -> FSQ codes -> the tokenizer's projection into its decoder, then to the model width
    want = model.code_proj(tok.from_fsq(tok.fsq.indices_to_codes(codes)))
    assert torch.allclose(model._code_inputs(codes, 0) - model.code_pos[1:4], want, atol=1e-6)
    names = {n for n, _ in model.named_parameters()}
    assert "code_table" not in names and "code_emb.weight" not in names  # a buffer: never trained
    assert "code_table" in model.state_dict()  # but saved with the model
    learned = tiny_forward(code_inputs="learned")
    assert "code_emb.weight" in {n for n, _ in learned.named_parameters()}
    with pytest.raises(ValueError, match="shape"):
        model.set_code_table(torch.zeros(10, 24))
    with pytest.raises(ValueError, match="learned"):
        learned.set_code_table(tok.code_table())


def test_prefix_lm_mask():
    p, c = 5, 4
    m = prefix_lm_mask(p, c)
    assert m[:p, :p].all(), "conditioning tokens see each other"
    assert not m[:p, p:].any(), "conditioning never sees SOS or codes"
    assert m[p:, :p].all(), "SOS and codes see the whole conditioning"
    assert torch.equal(m[p:, p:], torch.ones(c, c, dtype=torch.bool).tril()), "code k sees only codes <= k"


@pytest.mark.parametrize("code_inputs", ["tokenizer", "learned"])
def test_model_is_causal_over_codes_and_conditioned_on_everything(code_inputs):
    model = tiny_forward(code_inputs=code_inputs)
    b = batch()
    cond_len = model.cond.length

    def logits(bt):
        codes = bt[CODES]
        x = torch.cat(
            [
                model.cond(bt),
                model.sos.expand(len(codes), -1, -1) + model.code_pos[:1],
                model._code_inputs(codes[:, :-1], 0),
            ],
            1,
        )
        return model._run(x, model.mask)[:, cond_len:]

    base = logits(b)
    k = 6
    changed = dict(b, **{CODES: b[CODES].clone()})
    changed[CODES][:, k] = (changed[CODES][:, k] + 1) % 1920
    out = logits(changed)
    # Code k is an input at position k + 1 only: predictions 0..k do not move, later ones do.
    assert torch.equal(out[:, : k + 1], base[:, : k + 1])
    assert not torch.allclose(out[:, k + 1 :], base[:, k + 1 :])
    other_image = dict(b, **{keys.IMAGES: batch(seed=1)[keys.IMAGES]})
    assert not torch.allclose(logits(other_image)[:, 0], base[:, 0]), "the image conditions the first code"


@pytest.mark.parametrize("size", [1, 32])  # one observation; an evaluation batch / one per environment
@pytest.mark.parametrize("temperature, top_k", [(0.0, None), (1.0, 20)])
def test_kv_cached_decoding_equals_full_recomputation(temperature, top_k, size):
    model = tiny_forward(layers=3)
    for seed in range(2):
        b = batch(size, seed)
        g1, g2 = torch.Generator().manual_seed(seed), torch.Generator().manual_seed(seed)
        cached = model.generate(b, temperature=temperature, top_k=top_k, generator=g1, use_cache=True)
        full = model.generate(b, temperature=temperature, top_k=top_k, generator=g2, use_cache=False)
        assert cached.shape == (size, 15) and torch.equal(cached, full)


def test_a_kv_cache_with_capacity_writes_in_place_and_refuses_overflow():
    from amplify_wm.models.layers import KVCache

    grow, fixed = KVCache(), KVCache(capacity=5)
    k = [torch.randn(2, 3, n, 4) for n in (3, 1, 1)]
    for part in k:
        kg, _ = grow.append(0, part, part)
        kf, _ = fixed.append(0, part, part)
        assert torch.equal(kg, kf)
    buffer = fixed.keys[0]
    fixed_again = fixed.append(1, k[0], k[0])[0]  # another layer: its own buffer
    assert fixed.keys[0] is buffer and fixed_again.shape == (2, 3, 3, 4)  # allocated once per layer
    with pytest.raises(ValueError, match="capacity 5"):
        fixed.append(0, k[0], k[0])


def test_greedy_decoding_follows_the_training_logits():
    """Teacher-forcing the greedy plan: each argmax of the training pass is the generated code."""
    model = tiny_forward()
    b = batch()
    plan = model.generate(b)
    codes = plan
    x = torch.cat(
        [model.cond(b), model.sos.expand(3, -1, -1) + model.code_pos[:1], model._code_inputs(codes[:, :-1], 0)], 1
    )
    assert torch.equal(model._run(x, model.mask)[:, model.cond.length :].argmax(-1), plan)


def test_save_load_identical_outputs(tmp_path):
    model = tiny_forward()
    model.save_pretrained(tmp_path / "f")
    loaded = ForwardModel.from_pretrained(tmp_path / "f").eval()
    b = batch()
    assert torch.equal(model(b)[0], loaded(b)[0])
    assert torch.equal(model.generate(b), loaded.generate(b))
    torch.manual_seed(0)
    reg = TrackRegressor(RegressorConfig(cond=COND, hidden=32, layers=1, heads=2)).eval()
    reg.save_pretrained(tmp_path / "r")
    reg2 = TrackRegressor.from_pretrained(tmp_path / "r").eval()
    start = torch.rand(3, 1, 400, 2) * 2 - 1
    assert torch.equal(reg.predict(b, start), reg2.predict(b, start))
    with pytest.raises(CheckpointError, match="'track_regressor' model, not a 'forward'"):
        ForwardModel.from_pretrained(tmp_path / "r")


def test_bad_inputs_are_clear_errors():
    model = tiny_forward()
    b = batch()
    with pytest.raises(ValueError, match="channels first"):
        model(dict(b, **{keys.IMAGES: b[keys.IMAGES].permute(0, 1, 4, 2, 3).contiguous()}))
    with pytest.raises(ValueError, match=r"expected \(b, 1, 128, 128, 3\)"):
        model(dict(b, **{keys.IMAGES: torch.zeros(3, 1, 64, 64, 3, dtype=torch.uint8)}))
    with pytest.raises(ValueError, match="uint8"):
        model(dict(b, **{keys.IMAGES: b[keys.IMAGES].float()}))
    with pytest.raises(ValueError, match="another tokenizer"):
        model(dict(b, **{CODES: torch.full((3, 15), 5000)}))
    with pytest.raises(ValueError, match="text_emb"):
        model(dict(b, **{TEXT_EMB: torch.zeros(3, 512)}))


def test_load_rgb_refuses_wrong_size_and_non_rgb(tmp_path):
    Image.fromarray(np.zeros((64, 64, 3), np.uint8)).save(tmp_path / "small.png")
    Image.fromarray(np.zeros((128, 128, 4), np.uint8)).save(tmp_path / "rgba.png")
    with pytest.raises(ValueError, match="64x64"):
        load_rgb(str(tmp_path / "small.png"), (128, 128))
    with pytest.raises(ValueError, match="RGBA"):
        load_rgb(str(tmp_path / "rgba.png"), (128, 128))


def test_a_tokenizer_that_does_not_match_is_refused(tmp_path):
    torch.manual_seed(0)
    tok = MotionTokenizer(TokenizerConfig(hidden=32, heads=2))
    tok.save_pretrained(tmp_path / "a")
    fp = fingerprint(tmp_path / "a")
    _, got = load_tokenizer(tmp_path / "a", fp)
    assert got == fp
    torch.manual_seed(1)
    MotionTokenizer(TokenizerConfig(hidden=32, heads=2)).save_pretrained(tmp_path / "b")  # same config, other weights
    with pytest.raises(CheckpointError, match="not the one this model was trained on"):
        load_tokenizer(tmp_path / "b", fp)


# The reference's code inputs (the tokenizer's code vectors, a 4-D FSQ code linearly projected)
# make the later codes easy to copy forward but the first code, which only the image and text
# predict, slower to learn: they need a lower learning rate and more steps to memorise.
@pytest.mark.parametrize("code_inputs,lr,steps", [("tokenizer", 1e-3, 800), ("learned", 3e-3, 300)])
def test_overfits_a_few_episodes(mw_data, mw_tracks, code_inputs, lr, steps):
    """A tiny forward model memorises the (frozen, random) tokenizer's codes of two episodes."""
    from amplify_wm.data.dataset import DataConfig
    from amplify_wm.data.inputs import make_inputs
    from amplify_wm.models.encoders import TextEncoderConfig
    from amplify_wm.training.trainer import default_collate

    torch.manual_seed(0)
    tokenizer = MotionTokenizer(TokenizerConfig(hidden=32, heads=2)).eval()
    model = ForwardModel(
        ForwardConfig(cond=COND, hidden=64, layers=2, heads=4, dropout=0.0, code_dim=32, code_inputs=code_inputs)
    )
    if code_inputs == "tokenizer":
        model.set_code_table(tokenizer.code_table())  # the reference's code inputs (32 wide, projected to 64)
    data = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    inputs = make_inputs(model, data, "train", TextEncoderConfig(), str(mw_tracks.parent / "cache"), tokenizer)
    full = default_collate([inputs[i] for i in range(len(inputs))])
    assert full[CODES].unique().numel() > 10, "the targets must not be trivial"
    opt = torch.optim.AdamW(model.parameters(), lr=lr)
    for _ in range(steps):
        loss, _ = model(full)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    plan = model.generate(full)
    assert (plan == full[CODES]).float().mean() >= 0.9


def test_commands_end_to_end(mw_data, mw_tracks, tmp_path):
    torch.manual_seed(0)
    MotionTokenizer(TokenizerConfig(hidden=32, heads=2)).save_pretrained(tmp_path / "tok")
    common = [*data_args(mw_data, mw_tracks), *TINY_FORWARD, *QUIET, "--cache_dir", str(tmp_path / "cache")]
    assert (
        main(
            [
                "train",
                "forward",
                "--config",
                str(CONFIGS / "forward/tiny.yaml"),
                "--tokenizer",
                str(tmp_path / "tok"),
                "--out_dir",
                str(tmp_path / "fwd"),
                *common,
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "train",
                "regressor",
                "--config",
                str(CONFIGS / "regressor/tiny.yaml"),
                "--out_dir",
                str(tmp_path / "reg"),
                *common,
            ]
        )
        == 0
    )
    out = tmp_path / "eval.json"
    assert (
        main(
            [
                "eval",
                "forward",
                "--checkpoint",
                str(tmp_path / "fwd"),
                "--baseline",
                str(tmp_path / "reg"),
                "--split",
                "all",
                "--out",
                str(out),
                "--cache_dir",
                str(tmp_path / "cache"),
            ]
        )
        == 0
    )
    result = json.loads(out.read_text())
    assert {
        "amplify",
        "amplify_sampled",
        "zero_motion",
        "regression",
        "token_accuracy",
        "token_accuracy_sampled",
    } <= set(result)
    assert sorted(result["per_task"]) == ["button-press", "door-open"]  # scored per task too
    assert {"amplify", "regression", "zero_motion"} <= set(result["per_task"]["door-open"]["moving_points"])
    assert out.with_suffix(".gif").is_file()
    # predict-tracks on a real frame.
    frame = np.asarray(Image.open(out.with_suffix(".gif")).convert("RGB"))  # any RGB picture of the right size:
    frame = np.ascontiguousarray(frame[:128, :128])
    Image.fromarray(frame).save(tmp_path / "frame.png")
    pic = tmp_path / "pred.png"
    args = [
        "predict-tracks",
        "--checkpoint",
        str(tmp_path / "fwd"),
        "--image",
        str(tmp_path / "frame.png"),
        "--cache_dir",
        str(tmp_path / "cache"),
        "--out",
        str(pic),
    ]
    assert main([*args, "--prompt", "open the door"]) == 0
    assert Image.open(pic).size == (384, 384)
    assert main([*args, "--prompt", "  "]) == 2
    # Another tokenizer than the recorded one.
    torch.manual_seed(5)
    MotionTokenizer(TokenizerConfig(hidden=32, heads=2)).save_pretrained(tmp_path / "tok2")
    assert main([*args, "--prompt", "open the door", "--tokenizer", str(tmp_path / "tok2")]) == 2
