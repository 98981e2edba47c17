"""The motion tokenizer: causal masks really causal, save/load exact, clear errors for bad
checkpoints and bad tracks, an overfit on real Meta-World tracks, the CLI end to end, and every
ablation switch training.

Shape legend: b - batch, v - views, t - track frames, s - velocity steps (t - 1), l - codes,
n - points, q - FSQ dimensions.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import torch._dynamo  # noqa: F401  (see below)
from einops import rearrange
from tiny_model import QUIET, data_args

from amplify_wm.cli import main
from amplify_wm.commands.tokenizer import EvalTokenizerConfig, eval_tokenizer
from amplify_wm.config import to_dict
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.reader import DataError
from amplify_wm.metrics import moving_points, track_metrics
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
from amplify_wm.pretrained import CheckpointError

# Import order matters: Mesa's EGL (the `mw_data` fixture renders with it) loads libLLVM-15, and
# triton's bundled LLVM, imported lazily by torch._dynamo when the first optimizer is built,
# then segfaults. torch._dynamo imported above, at collection, loads triton before any EGL.

TINY_PRESET = Path(__file__).parents[1] / "configs/tokenizer/tiny.yaml"


def tiny_config(**overrides) -> TokenizerConfig:
    """A small tokenizer over 12 points (not 16: the horizon); everything else is the paper default."""
    kwargs = dict(num_points=12, hidden=32, heads=2, layers=2, dropout=0.0)
    return TokenizerConfig(**{**kwargs, **overrides})


def random_tracks(b: int, cfg: TokenizerConfig, seed: int = 0) -> torch.Tensor:
    """(b v t n 2) smooth random walks inside [-1, 1], steps of about 1 px at 128 px."""
    g = torch.Generator().manual_seed(seed)
    start = torch.rand(b, cfg.num_views, 1, cfg.num_points, 2, generator=g) * 1.4 - 0.7
    steps = torch.randn(b, cfg.num_views, cfg.horizon - 1, cfg.num_points, 2, generator=g) * 0.02
    return torch.cat([start, start + steps.cumsum(dim=2)], dim=2).clamp(-1, 1)


def changed_positions(a: torch.Tensor, b: torch.Tensor) -> list[int]:
    """Sequence positions (dim 1 of (b l q)) where two latents differ at all."""
    return [i for i in range(a.shape[1]) if not torch.equal(a[:, i], b[:, i])]


# ---------------------------------------------------------------------- 1. encoder masks


@torch.no_grad()
@pytest.mark.parametrize("k", [0, 6, 12])
def test_causal_encoder_latents_ignore_later_velocities(k):
    torch.manual_seed(0)
    cfg = tiny_config(encoder_mask="causal")
    model = MotionTokenizer(cfg).eval()
    tracks = random_tracks(3, cfg)
    # Velocity step j is tracks[:, :, j + 1] - tracks[:, :, j]: moving frames k + 2 ... changes
    # steps k + 1 ... and leaves steps 0 ... k as they were.
    later = tracks.clone()
    later[:, :, k + 2 :] += torch.randn_like(later[:, :, k + 2 :]) * 0.02
    later = later.clamp(-1, 1)
    assert torch.equal(later[:, :, : k + 2], tracks[:, :, : k + 2])

    z, z_later = model.encode_latent(tracks), model.encode_latent(later)  # (b s q)
    assert z.shape == (3, cfg.steps, len(cfg.fsq_levels))
    diff = changed_positions(z, z_later)
    assert diff, "changing later velocities changed no latent at all"
    assert min(diff) == k + 1, f"positions {diff} changed; only positions > {k} may"
    # The code indices inherit the property.
    assert torch.equal(model.encode(tracks)[:, : k + 1], model.encode(later)[:, : k + 1])


@torch.no_grad()
def test_full_encoder_mask_lets_early_latents_see_later_velocities():
    torch.manual_seed(0)
    cfg = tiny_config(encoder_mask="full")
    model = MotionTokenizer(cfg).eval()
    tracks = random_tracks(3, cfg)
    k = 6
    later = tracks.clone()
    later[:, :, k + 2 :] = (later[:, :, k + 2 :] + 0.05).clamp(-1, 1)
    diff = changed_positions(model.encode_latent(tracks), model.encode_latent(later))
    assert set(range(k + 1)) <= set(diff), f"with a full mask every position sees every step; changed: {diff}"


@torch.no_grad()
@pytest.mark.parametrize(("mask", "expected"), [("per_step", "only_j"), ("causal", "from_j"), ("full", "all")])
def test_one_changed_velocity_step_reaches_the_positions_the_mask_allows(mask, expected):
    """Shifting frames j + 1 ... by one constant changes velocity step j and no other."""
    torch.manual_seed(0)
    cfg = tiny_config(encoder_mask=mask)
    model = MotionTokenizer(cfg).eval()
    # On a 2^-10 grid, so that adding the shift and differencing again are exact in float32.
    tracks = (random_tracks(3, cfg).clamp(-0.9, 0.9) * 1024).round() / 1024
    j = 5
    moved = tracks.clone()
    moved[:, :, j + 1 :] += torch.tensor([32 / 1024, -16 / 1024])
    vel = lambda x: x[:, :, 1:] - x[:, :, :-1]  # noqa: E731
    assert changed_positions(
        rearrange(vel(tracks), "b v s n two -> b s (v n two)"), rearrange(vel(moved), "b v s n two -> b s (v n two)")
    ) == [j]
    diff = changed_positions(model.encode_latent(tracks), model.encode_latent(moved))
    want = {"only_j": [j], "from_j": list(range(j, cfg.steps)), "all": list(range(cfg.steps))}[expected]
    assert diff == want, f"{mask} mask: positions {diff} changed, expected {want}"


# ---------------------------------------------------------------------- 2. save / load


@pytest.mark.parametrize("decoder", ["classification", "regression"])
def test_save_load_round_trip_is_exact(tmp_path, decoder):
    torch.manual_seed(0)
    cfg = tiny_config(decoder=decoder, dropout=0.1)  # dropout on: eval mode must switch it off
    model = MotionTokenizer(cfg).eval()
    out = model.save_pretrained(tmp_path / "tok")
    meta = json.loads((out / "config.json").read_text())
    assert meta["model_type"] == "tokenizer" and isinstance(meta["format_version"], int)
    assert meta["config"] == to_dict(cfg)
    assert (out / "model.safetensors").is_file()
    assert not list(tmp_path.glob(".*partial")), "the temporary folder must be renamed away"

    loaded = MotionTokenizer.from_pretrained(out).eval()
    assert loaded.config == cfg
    a, b = model.state_dict(), loaded.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    tracks = random_tracks(4, cfg)
    with torch.no_grad():
        idx = model.encode(tracks)
        assert torch.equal(idx, loaded.encode(tracks))
        codes = model.indices_to_codes(idx)
        assert torch.equal(model.decode_logits(codes), loaded.decode_logits(codes))
        assert torch.equal(model.reconstruct(tracks), loaded.reconstruct(tracks))
        assert torch.equal(model.decode(idx, tracks[:, :, 0]), loaded.decode(idx, tracks[:, :, 0]))
        assert torch.equal(model(({"tracks": tracks}))[0], loaded({"tracks": tracks})[0])


# ---------------------------------------------------------------------- 3. bad checkpoints


def _saved(tmp_path, **overrides) -> Path:
    torch.manual_seed(0)
    return MotionTokenizer(tiny_config(**overrides)).save_pretrained(tmp_path / "tok")


def _edit_config(directory: Path, edit) -> None:
    path = directory / "config.json"
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))


def test_loading_another_model_type_names_both_types(tmp_path):
    d = _saved(tmp_path)
    _edit_config(d, lambda m: m.update(model_type="other"))
    with pytest.raises(CheckpointError, match=r"'other'.*'tokenizer'"):
        MotionTokenizer.from_pretrained(d)


def test_loading_a_config_with_an_unknown_key_fails(tmp_path):
    d = _saved(tmp_path)
    _edit_config(d, lambda m: m["config"].update(codebook_dim=7))
    with pytest.raises(CheckpointError, match="codebook_dim"):
        MotionTokenizer.from_pretrained(d)


def test_loading_weights_of_another_shape_names_the_mismatch(tmp_path):
    d = _saved(tmp_path, hidden=32)
    _edit_config(d, lambda m: m["config"].update(hidden=64))
    with pytest.raises(CheckpointError, match=r"shape mismatch.*enc_pos: \(15, 32\) vs \(15, 64\)"):
        MotionTokenizer.from_pretrained(d)


def test_loading_a_missing_directory_or_missing_parts_fails(tmp_path):
    with pytest.raises(CheckpointError, match="not a model directory"):
        MotionTokenizer.from_pretrained(tmp_path / "nope")
    d = _saved(tmp_path)
    _edit_config(d, lambda m: m.update(format_version=m["format_version"] + 1))
    with pytest.raises(CheckpointError, match="newer"):
        MotionTokenizer.from_pretrained(d)
    d = _saved(tmp_path)
    (d / "model.safetensors").write_bytes(b"not a safetensors file")
    with pytest.raises(CheckpointError, match="cannot read"):
        MotionTokenizer.from_pretrained(d)
    (d / "model.safetensors").unlink()
    with pytest.raises(CheckpointError, match="model.safetensors"):
        MotionTokenizer.from_pretrained(d)


# ---------------------------------------------------------------------- 4. bad tracks


def test_model_refuses_nan_out_of_range_and_misshapen_tracks():
    cfg = tiny_config()
    model = MotionTokenizer(cfg).eval()
    good = random_tracks(2, cfg)
    model.encode(good)
    nan = good.clone()
    nan[1, 0, 3, 2, 0] = float("nan")
    with pytest.raises(ValueError, match="NaN"):
        model.encode(nan)
    with pytest.raises(ValueError, match="NaN"):
        model({"tracks": nan})
    far = good.clone()
    far[0, 0, 5, 1, 1] = 1.5
    with pytest.raises(ValueError, match=r"\[-1, 1\].*1\.500"):
        model.encode(far)
    model.encode(good.clamp(-1, 1) * (1 + 1e-5))  # float noise at the border is fine
    want = r"expected \(b, 1, 16, 12, 2\)"
    for bad in (
        random_tracks(2, tiny_config(num_views=2)),  # views
        random_tracks(2, tiny_config(horizon=8)),  # horizon
        random_tracks(2, tiny_config(num_points=9)),  # points
        good[:, 0],  # no view axis
        good.transpose(2, 3),
    ):  # (b v n t 2)
        with pytest.raises(ValueError, match=want):
            model.encode(bad)


@pytest.fixture
def tracks_copy(mw_tracks, tmp_path):
    dst = tmp_path / "tracks"
    shutil.copytree(mw_tracks, dst)
    return dst


def _first_window_file(data, tracks) -> tuple[DataConfig, Path]:
    cfg = DataConfig(data=str(data), tracks=str(tracks), views=["corner"], val_fraction=0.0)
    ds = WindowDataset(cfg, "all")
    path = ds.track_files[int(ds.index[0, 0])]
    assert int(ds.index[0, 2]) == 0
    ds.close()
    return cfg, path


@pytest.mark.parametrize(("value", "message"), [(np.nan, "NaN"), (1e4, "far outside")])
def test_dataset_refuses_broken_track_values_naming_the_file(mw_data, tracks_copy, value, message):
    cfg, path = _first_window_file(mw_data, tracks_copy)
    WindowDataset(cfg, "all")[0]  # readable before the edit
    with h5py.File(path, "r+") as f:
        f["root/corner/tracks"][0, 3, 5, 0] = value  # window 0, step 3, point 5, x
    ds = WindowDataset(cfg, "all")
    with pytest.raises(DataError, match=rf"{path.name}.*{message}") as err:
        ds[0]
    assert str(path) in str(err.value)
    ds.close()


def test_dataset_without_track_files_says_to_run_tracks(mw_data, tmp_path):
    cfg = DataConfig(data=str(mw_data), tracks=str(tmp_path / "no_tracks"), views=["corner"], val_fraction=0.0)
    with pytest.raises(DataError, match=r"2 of 2 episodes have no track file.*amplify-wm tracks"):
        WindowDataset(cfg, "all")


# ---------------------------------------------------------------------- 5. eval refuses mismatches


def test_eval_refuses_data_that_does_not_fit_the_checkpoint(mw_data, mw_tracks, tmp_path):
    torch.manual_seed(0)
    cfg = tiny_config(num_points=400)  # the data's 20 x 20 grid, one view
    two_views = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner", "corner2"], val_fraction=0.0)
    model_dir = MotionTokenizer(cfg).save_pretrained(tmp_path / "run" / "model", extra={"data": to_dict(two_views)})
    with pytest.raises(CheckpointError, match=r"2 views, model.num_views is 1"):
        eval_tokenizer(EvalTokenizerConfig(checkpoint=str(tmp_path / "run"), split="all", gif=False))
    with pytest.raises(CheckpointError, match=r"data.horizon 8 != model.horizon 16"):
        eval_tokenizer(
            EvalTokenizerConfig(
                checkpoint=str(model_dir),
                split="all",
                gif=False,
                data=DataConfig(data=str(mw_data), tracks=str(mw_tracks), horizon=8, val_fraction=0.0),
            )
        )
    # The same checkpoint with data that fits evaluates (so the refusals above are about the fit).
    one_view = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    result = eval_tokenizer(
        EvalTokenizerConfig(
            checkpoint=str(model_dir),
            split="all",
            gif=False,
            data=one_view,
            batch_size=16,
            out=str(tmp_path / "eval.json"),
        )
    )
    assert result["windows"] == len(WindowDataset(one_view, "all"))
    assert not list(tmp_path.glob("run/eval_tokenizer*")), "a refused evaluation must write nothing"


def test_eval_refuses_a_checkpoint_without_data_config_or_of_another_model(tmp_path):
    torch.manual_seed(0)
    bare = MotionTokenizer(tiny_config()).save_pretrained(tmp_path / "bare")
    with pytest.raises(CheckpointError, match="records no data config"):
        eval_tokenizer(EvalTokenizerConfig(checkpoint=str(bare), gif=False))
    other = tmp_path / "other" / "model"
    other.mkdir(parents=True)
    (other / "config.json").write_text(json.dumps({"model_type": "forward_model", "format_version": 1, "config": {}}))
    with pytest.raises(CheckpointError, match="'forward_model' model, not a tokenizer"):
        eval_tokenizer(EvalTokenizerConfig(checkpoint=str(tmp_path / "other"), gif=False))
    with pytest.raises(CheckpointError, match="not found"):
        eval_tokenizer(EvalTokenizerConfig(checkpoint=str(tmp_path / "nope"), gif=False))


# ---------------------------------------------------------------------- 6. overfit on real tracks


def test_tiny_tokenizer_overfits_real_tracks_beyond_zero_motion(mw_data, mw_tracks):
    # 1. The 8 windows with the most motion, on every other row and column of the 20 x 20 grid
    #    (10 x 10 = 100 points: a quarter of the decoder's cost, the same tracks).
    cfg = DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0)
    ds = WindowDataset(cfg, "all")
    tracks = torch.stack([ds[i]["tracks"] for i in range(len(ds))])  # (windows 1 16 400 2)
    ds.close()
    grid = rearrange(tracks[:, :, 0], "b v (r c) two -> b v r c two", r=20)
    assert torch.allclose(grid[0, 0, :, 0, 1], grid[0, 0, 0, 0, 1].expand(20)), "points are not a row-major grid"
    tracks = rearrange(tracks, "b v t (r c) two -> b v t r c two", r=20)[:, :, :, ::2, ::2].flatten(3, 4)
    motion = (tracks[:, :, -1] - tracks[:, :, 0]).abs().mean(dim=(1, 2, 3))
    batch = tracks[motion.argsort(descending=True)[:8]]  # (8 1 16 100 2)
    zero = track_metrics(batch[:, :, :1].expand_as(batch), batch)
    assert zero["delta_auc"] < 0.95, f"zero motion is too strong a baseline on these windows: {zero}"

    # 2. Plain AdamW on that one batch. Δ_AUC sits on the zero-motion plateau for ~150 steps,
    #    passes 0.95 by ~250; after 400 steps seeds 0-3 reach 0.96-0.98 (the rounding-limited
    #    oracle, perfect classes, is 1.0).
    torch.manual_seed(0)
    model = MotionTokenizer(TokenizerConfig(num_points=100, hidden=64, heads=4, layers=2, dropout=0.0))
    optimizer = torch.optim.AdamW(model.parameters(), lr=5e-3)
    model.train()
    for _ in range(400):
        loss, _ = model({"tracks": batch})
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    # 3. Reconstruction through the codes.
    model.eval()
    recon = track_metrics(model.reconstruct(batch), batch)
    assert recon["delta_auc"] >= 0.95, f"tokenizer {recon} vs zero motion {zero}"
    assert recon["pixel_accuracy"] > zero["pixel_accuracy"], f"tokenizer {recon} vs zero motion {zero}"
    assert recon["mse"] < zero["mse"] / 2, f"tokenizer {recon} vs zero motion {zero}"

    # 4. Validation reports the moving points too, with their point-step count as the weight.
    with torch.no_grad():
        _, metrics = model({"tracks": batch})
    moving = moving_points(batch)
    assert metrics["_weights"]["moving_delta_auc"] == int(moving.sum()) > 0
    want = track_metrics(model.reconstruct(batch), batch, valid=moving)
    assert metrics["moving_delta_auc"] == pytest.approx(want["delta_auc"])
    assert metrics["moving_delta_auc"] < metrics["delta_auc"]  # the static background is the easy part


# ---------------------------------------------------------------------- 7. the CLI


def test_cli_trains_and_evaluates_a_tokenizer(mw_data, mw_tracks, tmp_path, capsys):
    run = tmp_path / "run"
    argv = [
        "train",
        "tokenizer",
        "--config",
        str(TINY_PRESET),
        *data_args(mw_data, mw_tracks),
        "--train.steps",
        "4",
        "--train.batch_size",
        "4",
        *QUIET,
        "--train.save_every",
        "2",
        "--train.warmup_steps",
        "1",
        "--out_dir",
        str(run),
    ]
    assert main(argv) == 0
    capsys.readouterr()
    meta = json.loads((run / "model" / "config.json").read_text())
    assert meta["model_type"] == "tokenizer" and meta["config"]["hidden"] == 128  # the preset's width
    assert meta["data"]["tracks"] == str(mw_tracks)  # eval finds its data from here
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["step_000002", "step_000004"]
    final = MotionTokenizer.from_pretrained(run / "model").state_dict()
    last = MotionTokenizer.from_pretrained(run / "checkpoints" / "step_000004" / "model").state_dict()
    assert all(torch.equal(final[k], last[k]) for k in final)
    lines = [json.loads(ln) for ln in (run / "train_log.jsonl").read_text().splitlines()]
    assert lines and lines[-1]["step"] == 4 and np.isfinite(lines[-1]["loss"])

    assert (
        main(["eval", "tokenizer", "--checkpoint", str(run), "--split", "all", "--gif", "false", "--batch_size", "16"])
        == 0
    )
    printed = json.loads(capsys.readouterr().out)
    result = json.loads((run / "eval_tokenizer_all.json").read_text())
    assert printed["out"] == str(run / "eval_tokenizer_all.json")
    assert {"reconstruction", "zero_motion", "codebook"} <= set(result)
    ds = WindowDataset(DataConfig(data=str(mw_data), tracks=str(mw_tracks), views=["corner"], val_fraction=0.0), "all")
    assert result["windows"] == len(ds) and result["episodes"] == 2
    tracks = torch.stack([ds[i]["tracks"] for i in range(len(ds))])
    ds.close()
    zero = track_metrics(tracks[:, :, :1].expand_as(tracks), tracks)
    for k, v in zero.items():
        assert result["zero_motion"][k] == pytest.approx(v, rel=1e-6), k
    assert set(result["reconstruction"]) == set(zero)
    assert all(0 <= result["reconstruction"][k] <= 1 for k in ("pixel_accuracy", "delta_auc"))
    book = result["codebook"]
    assert book["codebook_size"] == 1920 and 1 <= book["codes_used"] <= 1920
    assert 0 < book["codebook_usage"] <= 1 and book["codebook_usage"] == pytest.approx(book["codes_used"] / 1920)
    assert 1 <= book["perplexity"] <= book["codes_used"] + 1e-6

    assert main(["eval", "tokenizer", "--checkpoint", str(tmp_path / "nope")]) == 2
    assert "not found" in capsys.readouterr().err


# ---------------------------------------------------------------------- 8. ablation switches


def _train_step(model: MotionTokenizer, batch: dict) -> tuple[torch.Tensor, dict]:
    model.train()
    model.zero_grad(set_to_none=True)
    loss, metrics = model(batch)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    # The straight-through FSQ must pass gradients back to the encoder's input layer.
    assert model.vel_in.weight.grad is not None and model.vel_in.weight.grad.abs().sum() > 0
    assert model.queries.grad is not None and model.queries.grad.abs().sum() > 0
    return loss, metrics


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"decoder": "regression"},
        {"encoder_mask": "full"},
        {"encoder_mask": "per_step"},
        {"code_length": 4},
        {"horizon": 8},
        {"horizon": 4, "code_length": 2},
        {"fsq_levels": [8, 5, 5, 5]},
        {"window": 7},
        {"num_views": 2},
    ],
    ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "default",
)
def test_ablation_switches_train_and_decode(overrides):
    torch.manual_seed(0)
    cfg = tiny_config(**overrides)
    model = MotionTokenizer(cfg)
    tracks = random_tracks(2, cfg)
    _train_step(model, {"tracks": tracks})
    model.eval()
    with torch.no_grad():
        loss, metrics = model({"tracks": tracks})
        idx = model.encode(tracks)
        assert idx.shape == (2, cfg.codes) and idx.dtype == torch.int64
        assert cfg.codes == overrides.get("code_length", cfg.horizon - 1)
        assert 0 <= int(idx.min()) and int(idx.max()) < model.codebook_size
        out = model.decode_logits(model.indices_to_codes(idx))
        last = cfg.window**2 if cfg.decoder == "classification" else 2
        assert out.shape == (2, cfg.num_views, cfg.horizon - 1, cfg.num_points, last)
        recon = model.decode(idx, tracks[:, :, 0])
        assert recon.shape == tracks.shape and torch.equal(recon[:, :, 0], tracks[:, :, 0])
        assert torch.equal(recon, model.reconstruct(tracks))
        assert {"mse", "pixel_accuracy", "delta_auc"} <= set(metrics)


@pytest.mark.parametrize(
    ("field", "typo"), [("decoder", "clasification"), ("encoder_mask", "casual"), ("vision_weights", "ImageNet")]
)
def test_config_refuses_unknown_switch_values(field, typo):
    with pytest.raises(ValueError, match=rf"{field} must be one of .*{typo!r}"):
        tiny_config(**{field: typo})


def test_fsq_levels_set_the_codebook_size():
    assert MotionTokenizer(tiny_config(fsq_levels=[8, 5, 5, 5])).codebook_size == 1000
    assert MotionTokenizer(tiny_config()).codebook_size == 1920  # paper default [8, 8, 6, 5]


def test_view_weights_weight_the_per_view_losses():
    torch.manual_seed(0)
    cfg = tiny_config(num_views=2, views=["agentview", "eye_in_hand"])
    model = MotionTokenizer(cfg).eval()
    assert torch.allclose(model.view_weights, torch.tensor([0.9, 0.1]))  # paper: agent 0.9, wrist 0.1
    assert torch.allclose(
        MotionTokenizer(tiny_config(num_views=2, views=["a", "b"], view_weights={"a": 2, "b": 2})).view_weights,
        torch.tensor([0.5, 0.5]),
    )
    assert torch.allclose(MotionTokenizer(tiny_config(num_views=3)).view_weights, torch.full((3,), 1 / 3))
    with pytest.raises(ValueError, match="view_weights"):
        tiny_config(num_views=2, views=["a", "b"], view_weights={"a": 1.0})
    batch = {"tracks": random_tracks(3, cfg)}
    losses = {}
    for w in ([0.9, 0.1], [1.0, 0.0], [0.0, 1.0]):
        model.view_weights.copy_(torch.tensor(w))
        model.zero_grad(set_to_none=True)
        loss, _ = model(batch)
        loss.backward()
        losses[tuple(w)] = loss.detach()
        view1_grad = model.view_emb.grad[1].abs().sum()
        assert (view1_grad == 0) == (w[1] == 0), f"weights {w}: view-1 embedding gradient {view1_grad}"
    assert torch.allclose(losses[(0.9, 0.1)], 0.9 * losses[(1.0, 0.0)] + 0.1 * losses[(0.0, 1.0)], atol=1e-6)
    assert not torch.allclose(losses[(1.0, 0.0)], losses[(0.0, 1.0)])


@pytest.mark.parametrize("views", [["agentview", "eye_in_hand"], ["eye_in_hand", "agentview"]])
def test_view_weights_follow_camera_names_whatever_the_order(views):
    weights = dict(zip(views, MotionTokenizer(tiny_config(num_views=2, views=views)).view_weights.tolist()))
    assert weights == pytest.approx({"agentview": 0.9, "eye_in_hand": 0.1})
    # Cameras the paper names no weight for (Meta-World's, or any two-view config) weigh equally:
    # never 0.9 / 0.1 by list position.
    assert MotionTokenizer(tiny_config(num_views=2, views=["corner", "corner2"])).view_weights.tolist() == [0.5, 0.5]
    given = {"corner": 0.25, "corner2": 0.75}
    for order in (["corner", "corner2"], ["corner2", "corner"]):
        w = MotionTokenizer(tiny_config(num_views=2, views=order, view_weights=given)).view_weights.tolist()
        assert dict(zip(order, w)) == pytest.approx(given)
    with pytest.raises(ValueError, match="set views"):
        tiny_config(num_views=2, view_weights=given)
    with pytest.raises(ValueError, match="distinct"):
        tiny_config(num_views=2, views=["corner", "corner"])


def test_the_train_command_names_the_views_from_the_data_and_refuses_other_cameras():
    from amplify_wm.commands.tokenizer import TrainTokenizerConfig, check_data_fits_model, with_view_names
    from amplify_wm.data.dataset import DataConfig
    from amplify_wm.pretrained import CheckpointError

    cfg = with_view_names(
        TrainTokenizerConfig(data=DataConfig(views=["eye_in_hand", "agentview"]), model=tiny_config(num_views=2))
    )
    assert cfg.model.views == ["eye_in_hand", "agentview"]
    assert cfg.model.weights == pytest.approx([0.1, 0.9])
    with pytest.raises(CheckpointError, match="not the model's views"):
        check_data_fits_model(DataConfig(views=["agentview", "eye_in_hand"]), cfg.model, "eval")
    with pytest.raises(ValueError, match="not the model's views"):
        TrainTokenizerConfig(data=DataConfig(views=["corner", "corner2"]), model=cfg.model)


def test_image_conditioned_tokenizer_needs_local_imagenet_weights():
    pytest.importorskip("torchvision")
    from amplify_wm.models.encoders import RESNET18_FILE, WeightsUnavailable, resnet18_weights_path

    if resnet18_weights_path().is_file():
        pytest.skip(f"{resnet18_weights_path()} exists on this machine")
    with pytest.raises(WeightsUnavailable, match=RESNET18_FILE):
        MotionTokenizer(tiny_config(image_conditioned=True, vision_weights="imagenet"))


def test_image_conditioned_tokenizer_uses_the_images(tmp_path):
    pytest.importorskip("torchvision")
    torch.manual_seed(0)
    cfg = tiny_config(image_conditioned=True, vision_weights="none", num_views=2)
    model = MotionTokenizer(cfg)
    tracks = random_tracks(1, cfg)
    g = torch.Generator().manual_seed(0)
    images = torch.randint(0, 256, (1, 2, 128, 128, 3), dtype=torch.uint8, generator=g)  # (b v H W 3)
    _train_step(model, {"tracks": tracks, "images": images})
    assert all(not p.requires_grad for p in model.vision.trunk.parameters()), "the ResNet trunk is frozen"
    assert model.img_in.weight.grad.abs().sum() > 0
    model.eval()
    with torch.no_grad():
        z = model.encode_latent(tracks, images)
        assert z.shape == (1, cfg.steps, len(cfg.fsq_levels))
        assert not torch.equal(z, model.encode_latent(tracks, 255 - images)), "the latents ignore the images"
        with pytest.raises(ValueError, match="channels first"):
            model.encode_latent(tracks, rearrange(images, "b v h w c -> b v c h w"))
        with pytest.raises(ValueError, match="needs images"):
            model.encode_latent(tracks)
        with pytest.raises(ValueError, match="uint8"):
            model.encode_latent(tracks, images.float())
        with pytest.raises(ValueError, match=r"expected \(b, 2, 128, 128, 3\)"):
            model.encode_latent(tracks, images[:, :1])
    # A saved image-conditioned model loads (exactly) without the pretrained file: its own
    # weights replace the initialisation.
    d = model.save_pretrained(tmp_path / "tok")
    _edit_config(d, lambda m: m["config"].update(vision_weights="imagenet"))
    loaded = MotionTokenizer.from_pretrained(d).eval()
    assert loaded.vision.convention == "imagenet"  # the input convention follows the (edited) weights
    model.vision.convention = "imagenet"
    with torch.no_grad():
        assert torch.equal(loaded.encode(tracks, images), model.encode(tracks, images))


def test_zero_class_weight_scales_only_the_static_point_steps():
    torch.manual_seed(0)
    plain = MotionTokenizer(tiny_config()).eval()
    weighted = MotionTokenizer(tiny_config(zero_class_weight=0.05)).eval()
    weighted.load_state_dict(plain.state_dict())
    cfg = plain.config
    static = random_tracks(2, cfg)[:, :, :1].expand(-1, -1, cfg.horizon, -1, -1).contiguous()  # nothing moves
    with torch.no_grad():
        assert weighted({"tracks": static})[0] == pytest.approx(0.05 * float(plain({"tracks": static})[0]), rel=1e-5)
        moving = random_tracks(2, cfg)  # every step moves ~1 px: mostly non-centre classes
        assert weighted({"tracks": moving})[0] < plain({"tracks": moving})[0]
    with pytest.raises(ValueError, match="zero_class_weight"):
        tiny_config(zero_class_weight=0.0)
