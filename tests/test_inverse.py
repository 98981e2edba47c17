"""Inverse dynamics: the truncated normal, the discounted and masked loss, normalisation, heads, data, command."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
from tiny_model import QUIET, TINY_INVERSE, data_args

from amplify_wm.cli import main
from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.reader import DataError
from amplify_wm.models.forward import CODES, ConditioningConfig, ForwardConfig, ForwardModel
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
from amplify_wm.pretrained import CheckpointError, fingerprint, load_pretrained
from policy.inverse import (
    InverseConfig,
    InverseDynamics,
    VisionConfig,
    discount_weights,
    truncated_normal_log_prob,
    weighted_step_mean,
)

CONFIGS = Path(__file__).parents[1] / "configs"
VISION = VisionConfig(
    image_size=(32, 32), vision_weights="none", vision_frozen=False, vision_arch="cnn", vision_width=16
)


def tiny_inverse(**kw) -> InverseDynamics:
    torch.manual_seed(0)
    cfg = InverseConfig(
        vision=VISION,
        proprio_dim=3,
        action_dim=2,
        chunk_size=6,
        hidden=32,
        layers=2,
        heads=2,
        dropout=0.0,
        codebook_size=40,
        code_length=5,
        code_dim=8,
        denoiser_width=32,
        denoiser_blocks=1,
        diffusion_train_steps=20,
        diffusion_sample_steps=5,
        flow_steps=4,
    )
    model = InverseDynamics(dataclasses.replace(cfg, **kw))
    if model.use_codes:
        model.set_code_table(torch.randn(40, 8))
    return model


def toy_batch(b=4, seed=0, codes=True, valid=None):
    g = torch.Generator().manual_seed(seed)
    out = {
        keys.IMAGES: torch.randint(0, 256, (b, 1, 32, 32, 3), dtype=torch.uint8, generator=g),
        keys.PROPRIO: torch.randn(b, 3, generator=g) * 5 + 2,
        keys.ACTIONS: torch.rand(b, 6, 2, generator=g) * 1.6 - 0.8,
        keys.ACTION_MASK: torch.arange(6)[None].expand(b, -1) < (6 if valid is None else torch.tensor(valid)[:, None]),
    }
    if codes:
        out[CODES] = torch.randint(0, 40, (b, 5), generator=g)
    return out


# ---------------------------------------------------------------------- the truncated normal
@pytest.mark.parametrize("mean,std", [(0.3, 0.1), (0.99, 0.5), (-0.9, 0.05), (0.0, 2.0), (3.0, 0.5), (-4.0, 0.7)])
def test_truncated_normal_density_integrates_to_one_on_its_support(mean, std):
    x = torch.linspace(-1, 1, 400_001, dtype=torch.float64)
    p = truncated_normal_log_prob(
        x, torch.tensor(mean, dtype=torch.float64), torch.tensor(std, dtype=torch.float64)
    ).exp()
    assert torch.trapezoid(p, x).item() == pytest.approx(1.0, abs=1e-6)


def test_truncated_normal_log_prob_is_the_normal_renormalised():
    """log N(x; m, s) - log(Phi((1 - m) / s) - Phi((-1 - m) / s)), computed in float64 by hand;
    also where the mass sits far in a tail (mean 3 / std 0.3: the float32 CDF difference is ~1e-11)."""
    normal = torch.distributions.Normal(0.0, 1.0)
    for mean, std, x in [(0.2, 0.1, 0.35), (-0.7, 0.4, 1.0), (0.9, 0.1, -1.0), (3.0, 0.3, 0.9)]:
        m, s, xx = (torch.tensor(v, dtype=torch.float64) for v in (mean, std, x))
        want = (
            -0.5 * ((xx - m) / s) ** 2
            - 0.5 * math.log(2 * math.pi)
            - torch.log(s)
            - torch.log(normal.cdf((1 - m) / s) - normal.cdf((-1 - m) / s))
        )
        got32 = truncated_normal_log_prob(xx.float(), m.float(), s.float())
        assert torch.isfinite(got32)
        assert float(got32) == pytest.approx(float(want), rel=1e-4, abs=1e-3)


# ---------------------------------------------------------------------- the loss
def test_discount_weights_and_the_weighted_step_mean_by_hand():
    assert torch.allclose(discount_weights(4, 0.5), torch.tensor([1.0, 0.5, 0.25, 0.125]))
    per_step = torch.tensor([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]])
    w = discount_weights(3, 0.5)[None] * torch.tensor([[1.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    # (1*1 + 0.5*2 + 1*4) / (1 + 0.5 + 1)
    assert float(weighted_step_mean(per_step, w)) == pytest.approx(6.0 / 2.5)


@torch.no_grad()
def test_gaussian_loss_is_the_discounted_truncated_nll_by_hand():
    model = tiny_inverse(gamma=0.9, std=0.2).eval()
    b = toy_batch(valid=[6, 3, 1, 6])
    loss, _ = model(b)
    mean = torch.tanh(model.head.mean(model.features(b)))  # (b k a)
    normal = torch.distributions.Normal(mean.double(), 0.2)
    target = b[keys.ACTIONS].double()  # action_norm none: the raw actions are the targets
    log_z = torch.log(normal.cdf(torch.tensor(1.0)) - normal.cdf(torch.tensor(-1.0)))
    nll = -(normal.log_prob(target) - log_z).sum(-1)  # (b k)
    w = 0.9 ** torch.arange(6.0, dtype=torch.float64)[None] * b[keys.ACTION_MASK].double()
    assert float(loss) == pytest.approx(float((nll * w).sum() / w.sum()), rel=1e-5)


def test_masked_steps_change_neither_loss_nor_gradient_while_zero_padding_uses_them():
    b = toy_batch(valid=[6, 2, 4, 1])
    other = dict(b)
    other[keys.ACTIONS] = torch.where(b[keys.ACTION_MASK][..., None], b[keys.ACTIONS], torch.tensor(0.77))

    def loss_and_grads(model, batch):
        model.zero_grad()
        loss, _ = model(batch)
        loss.backward()
        return loss.detach(), [p.grad.clone() for p in model.parameters() if p.grad is not None]

    masked = tiny_inverse(pad_mode="mask").train()
    la, ga = loss_and_grads(masked, b)
    lb, gb = loss_and_grads(masked, other)
    assert torch.equal(la, lb) and all(torch.equal(x, y) for x, y in zip(ga, gb))
    zero = tiny_inverse(pad_mode="zero").train()
    la, _ = loss_and_grads(zero, b)
    lb, _ = loss_and_grads(zero, other)
    assert not torch.isclose(la, lb), "zero padding trains on the padded steps"
    with pytest.raises(ValueError, match="action_mask"):
        masked({k: v for k, v in b.items() if k != keys.ACTION_MASK})


# ---------------------------------------------------------------------- normalisation, save / load
def test_normalisation_statistics_survive_save_and_load_and_map_raw_units(tmp_path):
    model = tiny_inverse(action_norm="minmax").eval()
    stats = {
        "proprio_mean": torch.tensor([2.0, -1.0, 0.5]),
        "proprio_std": torch.tensor([5.0, 0.1, 1e-9]),
        "action_low": torch.tensor([-3.0, 10.0]),
        "action_high": torch.tensor([1.0, 10.0]),
    }
    model.set_normalization(**stats)
    raw = torch.tensor([[[-3.0, 10.0], [1.0, 10.0], [-1.0, 10.0]]])
    assert torch.allclose(model.normalize_actions(raw)[..., 0], torch.tensor([[-1.0, 1.0, 0.0]]))
    assert torch.allclose(model.denormalize_actions(model.normalize_actions(raw)), raw)
    assert torch.allclose(model.normalize_proprio(torch.tensor([[7.0, -0.9, 3.5]])), torch.tensor([[1.0, 1.0, 3.0]]))
    b = toy_batch()
    before = model.predict(b)
    assert (before[..., 0] >= -3 - 1e-5).all() and (before[..., 0] <= 1 + 1e-5).all()
    assert torch.allclose(before[..., 1], torch.tensor(10.0))  # a constant dimension comes back constant
    model.save_pretrained(tmp_path / "inv")
    loaded = load_pretrained(tmp_path / "inv")
    assert isinstance(loaded, InverseDynamics)
    for name, value in stats.items():
        assert torch.equal(getattr(loaded, name), value)
    assert torch.equal(loaded.predict(b), before)


def test_behaviour_cloning_needs_no_codes_and_refuses_them():
    bc = tiny_inverse(use_codes=False).eval()
    assert "code_table" not in bc.state_dict()
    assert bc.predict({**toy_batch(codes=False), CODES: None}).shape == (4, 6, 2)
    bc(toy_batch(codes=False))
    with pytest.raises(ValueError, match="takes no 'codes'"):
        bc(toy_batch())
    amplify = tiny_inverse().eval()
    with pytest.raises(ValueError, match="needs 'codes'"):
        amplify.predict(toy_batch(codes=False))
    with pytest.raises(ValueError, match="another tokenizer"):
        amplify.predict({**toy_batch(), CODES: torch.full((4, 5), 40)})
    with pytest.raises(ValueError, match="proprio"):
        amplify.predict({**toy_batch(), keys.PROPRIO: torch.zeros(4, 5)})


@pytest.mark.parametrize("head,steps,drop", [("gaussian", 100, 0.1), ("diffusion", 150, 0.5), ("flow", 200, 0.6)])
def test_each_head_learns_a_toy_batch_and_samples_chunks(head, steps, drop):
    """The loss of a fixed batch falls to a share ``drop`` of its start (the noise-prediction losses
    are measured with fixed noise, so the comparison sees the model, not the draw)."""
    model = tiny_inverse(head=head).train()
    b = toy_batch(b=8, valid=[6, 6, 5, 4, 6, 3, 6, 2])

    @torch.no_grad()
    def fixed_loss():
        return float(model(b, generator=torch.Generator().manual_seed(123))[0])

    start = fixed_loss()
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    for _ in range(steps):
        loss, _ = model(b)
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert fixed_loss() < drop * start, (head, start, fixed_loss())
    out = model.predict(b, generator=torch.Generator().manual_seed(0))
    assert out.shape == (8, 6, 2) and torch.isfinite(out).all() and out.abs().max() <= 1
    again = model.predict(b, generator=torch.Generator().manual_seed(0))
    assert torch.equal(out, again), "seeded sampling repeats"
    if head == "gaussian":  # its mean is the prediction: it must have moved to the targets
        err = ((out - b[keys.ACTIONS]) ** 2).mean(-1)[b[keys.ACTION_MASK]].mean()
        assert err < 0.02


def test_learned_std_is_a_parameter_and_fixed_is_not():
    assert any(n.startswith("head.log_std") for n, _ in tiny_inverse(learn_std=True).named_parameters())
    assert not any("std" in n for n, _ in tiny_inverse().named_parameters())
    with pytest.raises(ValueError, match="std"):
        InverseConfig(std=5.0)


def test_paper_size_parameter_count():
    """Ours at the paper preset (2 views, frozen ResNet-18): 69.0M = 11.2M ResNet-18 + 56.7M decoder
    (4 blocks of self-attention, MLP, cross-attention, MLP) + the rest; the paper's 57M is the model
    without the frozen encoder (57.8M here; tests/test_reference_fidelity.py)."""
    model = InverseDynamics(
        InverseConfig(vision=VisionConfig(vision_weights="none", num_views=2), proprio_dim=9, action_dim=7)
    )
    total = sum(p.numel() for p in model.parameters())
    assert sum(p.numel() for p in model.vision.parameters()) == 11_176_512
    assert sum(p.numel() for p in model.blocks.parameters()) == 56_702_976
    assert 68.9e6 < total < 69.1e6


# ---------------------------------------------------------------------- data
def test_windows_carry_proprio_actions_and_the_mask_past_the_episode_end(mw_data, mw_tracks):
    cfg = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    ds = WindowDataset(cfg, "all", fields=(keys.PROPRIO, keys.ACTIONS), action_chunk=16)
    ref = ds.refs[0]
    with h5py.File(ref.path) as f:
        demo = f["data"][f"demo_{ref.index}"]
        actions, proprio = demo["actions"][:], demo["obs"]["proprio"][:]
    idx = ds.episode_windows(0)
    n = len(idx)
    assert n == len(actions)
    first, last = ds[int(idx[0])], ds[int(idx[-1])]
    assert set(first) == {keys.PROPRIO, keys.ACTIONS, keys.ACTION_MASK}
    assert first[keys.ACTIONS].shape == (16, actions.shape[1]) and first[keys.ACTION_MASK].dtype == torch.bool
    assert torch.equal(first[keys.PROPRIO], torch.from_numpy(proprio[0]))
    assert torch.equal(first[keys.ACTIONS][: min(16, n)], torch.from_numpy(actions[:16]))
    assert last[keys.ACTION_MASK].tolist() == [True] + [False] * 15
    assert torch.equal(last[keys.ACTIONS][0], torch.from_numpy(actions[-1]))
    assert not last[keys.ACTIONS][1:].any(), "steps past the end are zero"


def _copy_data(mw_data, tmp_path) -> Path:
    data = tmp_path / "data"
    shutil.copytree(mw_data, data)
    return data


def test_missing_or_nan_actions_and_unknown_tasks_are_clear_errors(mw_data, mw_tracks, tmp_path):
    data = _copy_data(mw_data, tmp_path)
    cfg = DataConfig(data=str(data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    fields = (keys.PROPRIO, keys.ACTIONS)
    with h5py.File(data / "door-open.hdf5", "a") as f:
        f["data/demo_0/actions"][3, 1] = np.nan
    with pytest.raises(DataError, match=r"door-open\.hdf5: metaworld/door-open/demo_0: actions hold 1 NaN"):
        WindowDataset(cfg, "all", fields=fields)
    with h5py.File(data / "door-open.hdf5", "a") as f:
        del f["data/demo_0/actions"]
    with pytest.raises(DataError, match=r"door-open\.hdf5: metaworld/door-open/demo_0 has no actions"):
        WindowDataset(cfg, "all", fields=fields)
    WindowDataset(cfg, "all")  # the tracks alone do not need actions
    with pytest.raises(DataError, match="no demo file for task"):
        WindowDataset(dataclasses.replace(cfg, tasks=["button-press", "drawer-open"]), "all", fields=fields)
    only = WindowDataset(dataclasses.replace(cfg, tasks=["button-press"]), "all", fields=(keys.PROPRIO,))
    assert {r.task for r in only.refs} == {"button-press"}


def test_episodes_per_task_keeps_the_first_k_training_episodes(mw_data, mw_tracks):
    cfg = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0, episodes_per_task=1)
    assert len(WindowDataset(cfg, "train").refs) == 2  # one per task
    with pytest.raises(DataError, match="fewer training episodes"):
        WindowDataset(dataclasses.replace(cfg, episodes_per_task=2), "train")
    with pytest.raises(ValueError, match="episodes_per_task"):
        DataConfig(episodes_per_task=0)


# ---------------------------------------------------------------------- the command
def _frozen_stages(tmp_path) -> tuple[Path, Path]:
    """A (random) tokenizer and a forward model recorded as trained on its codes."""
    from amplify_wm.config import to_dict
    from amplify_wm.models.encoders import TextEncoderConfig

    torch.manual_seed(0)
    tok = MotionTokenizer(TokenizerConfig(hidden=32, heads=2))
    tok.save_pretrained(tmp_path / "tok")
    fwd = ForwardModel(
        ForwardConfig(
            cond=ConditioningConfig(vision_weights="none", vision_input_size=64),
            hidden=32,
            layers=1,
            heads=2,
            dropout=0.0,
            code_dim=32,
            tokenizer_fingerprint=fingerprint(tmp_path / "tok"),
        )
    )
    fwd.set_code_table(tok.code_table())
    fwd.save_pretrained(tmp_path / "fwd", extra={"text": to_dict(TextEncoderConfig())})
    return tmp_path / "tok", tmp_path / "fwd"


def _common(mw_data, mw_tracks, tmp_path) -> list[str]:
    return [
        *data_args(mw_data, mw_tracks),
        *TINY_INVERSE,
        "--train.batch_size",
        "8",
        *QUIET,
        "--train.warmup_steps",
        "1",
        "--train.save_every",
        "2",
        "--train.log_every",
        "1",
        "--cache_dir",
        str(tmp_path / "cache"),
    ]


def test_train_inverse_end_to_end_two_phases_and_resume(mw_data, mw_tracks, tmp_path):
    tok, fwd = _frozen_stages(tmp_path)
    out = tmp_path / "inv"
    args = [
        "train",
        "inverse",
        "--config",
        str(CONFIGS / "inverse/tiny.yaml"),
        "--tokenizer",
        str(tok),
        "--forward",
        str(fwd),
        "--out_dir",
        str(out),
        *_common(mw_data, mw_tracks, tmp_path),
    ]
    assert main([*args, "--train.steps", "2", "--finetune_steps", "2"]) == 0
    for folder in ("phase1/model", "phase2/model", "model"):
        assert (out / folder / "model.safetensors").is_file(), folder
    meta = json.loads((out / "model" / "config.json").read_text())
    assert meta["phase"] == 2 and meta["step"] == 2
    assert meta["config"]["forward_fingerprint"] == fingerprint(fwd)
    assert meta["config"]["tokenizer_fingerprint"] == fingerprint(tok)
    assert meta["config"]["proprio_dim"] == 4 and meta["config"]["action_dim"] == 4
    # One cache per kind, no validation split here: the plans, and the true tracks' codes in the file
    # every model of this tokenizer and data shares.
    assert len(list((tmp_path / "cache").glob("inverse_plans_*.h5"))) == 1
    assert len(list((tmp_path / "cache").glob("codes_*.h5"))) == 1
    model = InverseDynamics.from_pretrained(out / "model")
    assert model.tokenizer_fingerprint == fingerprint(tok) and model.use_codes and model.chunk_size == 16
    # The plans are the forward model's greedy codes of those windows.
    plans_file = next((tmp_path / "cache").glob("inverse_plans_*.h5"))
    with h5py.File(plans_file) as f:
        plans = f[CODES][:]
    assert plans.shape[1] == 15 and plans.dtype == np.int64
    # Resume with a longer phase 2: phase 1 is finished (not retrained), phase 2 continues from step 2.
    phase1 = (out / "phase1/model/model.safetensors").stat().st_mtime_ns
    assert main([*args, "--train.steps", "2", "--finetune_steps", "4", "--resume"]) == 0
    assert (out / "phase1/model/model.safetensors").stat().st_mtime_ns == phase1
    steps = [json.loads(line)["step"] for line in (out / "phase2/train_log.jsonl").read_text().splitlines()]
    assert steps == [1, 2, 3, 4]  # continued from the step-2 checkpoint, its log trimmed to it
    assert json.loads((out / "model" / "config.json").read_text())["step"] == 4


def test_behaviour_cloning_command_and_stage_mismatches(mw_data, mw_tracks, tmp_path, capsys):
    tok, fwd = _frozen_stages(tmp_path)
    common = [*_common(mw_data, mw_tracks, tmp_path), "--train.steps", "2"]
    tiny = ["train", "inverse", "--config", str(CONFIGS / "inverse/tiny.yaml")]
    bc = tmp_path / "bc"
    assert (
        main(
            [
                *tiny,
                "--model.use_codes",
                "false",
                "--tokenizer",
                "null",
                "--forward",
                "null",
                "--finetune_steps",
                "0",
                "--out_dir",
                str(bc),
                *common,
            ]
        )
        == 0
    )
    assert (bc / "model").is_dir() and not (bc / "phase2").exists()
    assert not InverseDynamics.from_pretrained(bc / "model").use_codes
    # BC with a tokenizer named: refused, not ignored.
    assert (
        main(
            [
                *tiny,
                "--model.use_codes",
                "false",
                "--tokenizer",
                str(tok),
                "--forward",
                "null",
                "--finetune_steps",
                "0",
                "--out_dir",
                str(tmp_path / "x"),
                *common,
            ]
        )
        == 2
    )
    assert "set tokenizer null" in capsys.readouterr().err
    # A forward checkpoint where the tokenizer should be.
    with pytest.raises(CheckpointError, match="not a tokenizer"):
        from amplify_wm.config import load_config
        from policy.train import TrainInverseConfig, train_inverse

        train_inverse(
            load_config(
                TrainInverseConfig,
                CONFIGS / "inverse/tiny.yaml",
                [*common, "--tokenizer", str(fwd), "--forward", str(fwd), "--out_dir", str(tmp_path / "y")],
            )
        )
    # A tokenizer the forward model was not trained on.
    torch.manual_seed(7)
    MotionTokenizer(TokenizerConfig(hidden=32, heads=2)).save_pretrained(tmp_path / "tok2")
    with pytest.raises(CheckpointError, match="another tokenizer"):
        train_inverse(
            load_config(
                TrainInverseConfig,
                CONFIGS / "inverse/tiny.yaml",
                [
                    *common,
                    "--tokenizer",
                    str(tmp_path / "tok2"),
                    "--forward",
                    str(fwd),
                    "--out_dir",
                    str(tmp_path / "z"),
                ],
            )
        )
    assert not (tmp_path / "z" / "model").exists()
