"""Where the paper presets and file interop follow the authors' reference implementation.

The decoder's block order and size, border classes, the authors' track-file conventions (column-
major grid, CoTracker pixels, vertically flipped LIBERO frames), the image encoder's input
convention, and the command line's handling of expected errors versus bugs.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from amplify_wm.data import keys
from amplify_wm.data.dataset import DataConfig, WindowDataset
from amplify_wm.data.libero import LiberoReader
from amplify_wm.data.reader import DataError
from amplify_wm.models.layers import Block
from amplify_wm.models.tokenizer import MotionTokenizer, TokenizerConfig
from amplify_wm.tracks.classes import displacement_classes
from amplify_wm.tracks.grid import grid_points, unnormalise
from amplify_wm.tracks.io import read_tracks, write_tracks

S = 20  # grid side
N = S * S


# ---------------------------------------------------------------------- the tokenizer decoder
def test_decoder_block_runs_self_attention_mlp_cross_attention_mlp_in_that_order():
    block = Block(16, 2, dropout=0.0, cross=True)
    order = []
    for name in ("attn", "mlp", "xattn", "mlp_x"):
        getattr(block, name).register_forward_hook(lambda *_, n=name: order.append(n))
    block(torch.randn(2, 3, 16), memory=torch.randn(2, 5, 16))
    assert order == ["attn", "mlp", "xattn", "mlp_x"]
    plain = Block(16, 2, dropout=0.0)  # encoder / forward-model block: self-attention -> MLP only
    assert not hasattr(plain, "xattn") and not hasattr(plain, "mlp_x")


def test_paper_tokenizer_has_the_reference_head_and_31m_parameters():
    model = MotionTokenizer(TokenizerConfig(num_views=2, views=["agentview", "eye_in_hand"]))
    n = sum(p.numel() for p in model.parameters())
    print(f"paper tokenizer: {n / 1e6:.2f}M parameters (paper: 31M)")
    assert 30.5e6 < n < 31.5e6
    d = model.config.hidden
    assert tuple(model.head_in.weight.shape) == (256, 3 * d)  # on cat[x, point emb, view emb]
    assert tuple(model.head_mid.weight.shape) == (d, 256)
    assert tuple(model.head_out.weight.shape) == (225, d)
    assert not any("code_pos" in k for k in model.state_dict())  # no positional embedding on the codes


def _param_counts() -> dict[str, dict]:
    """benchmarks/param_counts.py's counts of the paper presets (the numbers docs/RESULTS.md quotes)."""
    import importlib.util

    path = Path(__file__).parents[1] / "benchmarks/param_counts.py"
    spec = importlib.util.spec_from_file_location("param_counts", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.paper_counts()


def test_paper_presets_have_the_papers_parameter_counts():
    """Paper Table "Hyperparameters": tokenizer 31M, forward model 70M, inverse model 57M, each within 3%.

    The forward model's 70M includes its frozen ResNet-18 (59.1M without); the inverse model's 57M
    does not (69.0M with it): the reference's InverseDynamics reads image tokens from a separate
    encoder. What separates our inverse total from the paper's number is exactly that encoder."""
    counts = _param_counts()
    for name, paper in (("tokenizer", 31e6), ("forward", 70e6), ("inverse", 57e6)):
        row = counts[name]
        print(f"paper {name}: {row['compared'] / 1e6:.2f}M (paper: {paper / 1e6:.0f}M)")
        assert row["published"] == paper and abs(row["compared"] / paper - 1) <= 0.03, (name, row)
    resnet18_trunk = 11_689_512 - (512 * 1000 + 1000)  # torchvision's ResNet-18 without its classifier
    for name in ("forward", "regressor", "inverse"):
        assert counts[name]["frozen"] == resnet18_trunk, (name, counts[name])
    assert counts["forward"]["compared"] == counts["forward"]["total"]
    assert counts["inverse"]["compared"] == counts["inverse"]["total"] - resnet18_trunk
    assert counts["video_avdc"]["total"] == 201_152_929  # AVDC's UnetMW: 201,087,649 (+0.03 %)


def test_point_head_equals_x_plus_mlp_of_the_concatenation():
    torch.manual_seed(0)
    model = MotionTokenizer(TokenizerConfig(num_views=2, num_points=6, hidden=16, heads=2, dropout=0.0)).eval()
    codes = model.fsq.indices_to_codes(torch.randint(0, 1920, (2, 15)))
    x = model.queries.expand(2, -1, -1)
    memory = model.from_fsq(codes)
    for block in model.decoder:
        x = block(x, memory=memory)
    x = model.dec_norm(x)  # (b s d)
    b, s, d = x.shape
    v, n = model.config.num_views, model.config.num_points
    xs = x[:, None, :, None].expand(b, v, s, n, d)
    cat = torch.cat(
        [
            xs,
            model.point_emb[None, None, None].expand(b, v, s, n, d),
            model.view_emb[None, :, None, None].expand(b, v, s, n, d),
        ],
        dim=-1,
    )
    want = model.head_out(xs + model.head_mid(torch.relu(model.head_in(cat))))
    torch.testing.assert_close(model.decode_logits(codes), want, atol=1e-5, rtol=1e-5)


# ---------------------------------------------------------------------- border classes
def _reference_classes(points: np.ndarray, size: int = 128, window: int = 15) -> np.ndarray:
    """The definition, written out: pixels clamped to [0, S - 1], rounded, differenced, clamped to the window."""
    r = window // 2
    px = np.round(np.clip((points.astype(np.float64) + 1) * size / 2, 0, size - 1))
    d = np.clip(px[..., 1:, :, :] - px[..., :-1, :, :], -r, r).astype(np.int64)
    return (d[..., 0] + r) * window + (d[..., 1] + r)


def test_border_classes_clamp_pixels_before_rounding():
    # Normalised 1.0 is pixel 128 = S: clamped to 127 first. A point moving from 126.6 (-> 127)
    # to the bottom-right border stays in place; without the clamp it would move one class.
    start = (126.6 / 64) - 1
    pts = np.array([[[start, start]], [[1.0, 1.0]]], np.float32)  # (t=2 n=1 2)
    zero = (15 * 15) // 2
    assert displacement_classes(pts)[0, 0] == zero
    assert displacement_classes(torch.from_numpy(pts))[0, 0] == zero
    pts = np.array([[[-1.0, -1.0]], [[-1.0 + 0.3 / 64, -1.0]]], np.float32)  # top-left border: 0 -> 0.3 px
    assert displacement_classes(pts)[0, 0] == zero
    rng = np.random.default_rng(0)  # random tracks that often touch or cross the borders
    tracks = np.clip(rng.uniform(-1.05, 1.05, (4, 16, 50, 2)), -1, 1).astype(np.float32)
    tracks[:, :, :10] = rng.choice([-1.0, 1.0], (4, 16, 10, 2))
    np.testing.assert_array_equal(displacement_classes(tracks), _reference_classes(tracks))
    np.testing.assert_array_equal(displacement_classes(torch.from_numpy(tracks)).numpy(), _reference_classes(tracks))


# ---------------------------------------------------------------------- the authors' files
def _reference_grid_xy(size: int = 128) -> np.ndarray:
    """(n 2) (x, y) query pixels as the authors' preprocessing lays them out: column-major, no shift."""
    axis = np.linspace(-1 + 1 / S, 1 - 1 / S, S)
    xx, yy = np.meshgrid(axis, axis, indexing="ij")  # xx[i, j] = axis[i]: x is the outer loop
    return ((np.stack([xx.ravel(), yy.ravel()], -1) + 1) * size / 2).astype(np.float32)


DOT = (5, 7)  # (grid row, grid col) of the point that follows the dot


def _authors_libero(tmp_path, t_len: int = 6, size: int = 128):
    """A LIBERO demo file (frames stored upside down) and the authors' track file of it.

    The authors flip the frames vertically (``frames[:, ::-1]``) and track the column-major grid
    with CoTracker (pixel centres at integers). One grid point follows a bright dot; every other
    point stays where it was seeded.
    """
    grid = _reference_grid_xy(size)  # (n 2)
    k_ref = DOT[1] * S + DOT[0]  # column-major index of grid point (row 5, col 7)
    upright = np.zeros((t_len, size, size, 3), np.uint8)
    xy = np.repeat(np.repeat(grid[None, None], t_len, 0), 16, 1).copy()  # (t h n 2)
    path_xy = grid[k_ref] + np.stack([np.arange(t_len + 16) * 2.0, np.arange(t_len + 16) * 1.0], -1)  # (x, y)
    for t in range(t_len):
        x, y = path_xy[t]
        upright[t, int(round(y)), int(round(x))] = 255  # the dot's pixel: CoTracker's centre at (x, y)
        xy[t, :, k_ref] = path_xy[t : t + 16]
    folder = tmp_path / "libero_object"
    folder.mkdir()
    with h5py.File(folder / "pick_up_the_dot_demo.hdf5", "w") as f:
        obs = f.create_group("data/demo_0/obs")
        obs["agentview_rgb"] = upright[:, ::-1]  # as LIBERO stores it: upside down
        obs["joint_states"] = np.zeros((t_len, 7))
        obs["gripper_states"] = np.zeros((t_len, 2))
        f["data/demo_0/actions"] = np.zeros((t_len, 7))
    tracks = tmp_path / "tracks"
    file = tracks / "libero_object" / "pick_up_the_dot_demo" / "demo_0.hdf5"
    file.parent.mkdir(parents=True)
    with h5py.File(file, "w") as f:  # the authors' layout: no attributes at all
        f["root/agentview/tracks"] = xy
        f["root/agentview/vis"] = np.ones(xy.shape[:-1], np.float32)
    return folder, tracks, file, xy


def test_authors_libero_tracks_line_up_with_their_frames_and_our_grid(tmp_path):
    folder, tracks, _, _ = _authors_libero(tmp_path)
    cfg = DataConfig(source="libero", data=str(folder), tracks=str(tracks), views=["agentview"], val_fraction=0.0)
    ds = WindowDataset(cfg, "all", fields=(keys.TRACKS, keys.IMAGES))
    assert ds.orientation == "flip_vertical"  # the convention the tracks were made with
    k = DOT[0] * S + DOT[1]  # our (row-major) index of the dot's grid point
    ours = grid_points(S)
    for t in range(len(ds)):
        item = ds[t]
        rc = unnormalise(item[keys.TRACKS][0].numpy(), (128, 128))  # (h n 2) our pixel convention
        # Frame t: the dot sits in the pixel that point k's track says (our pixel j covers [j, j + 1)).
        r, c = np.floor(rc[0, k]).astype(int)
        assert item[keys.IMAGES][0, r, c].tolist() == [255, 255, 255], f"frame {t}: dot not at the track"
        assert int(item[keys.IMAGES][0].sum()) == 3 * 255  # and nowhere else
    # Every point pairs with our grid point of the same index (within the half-pixel convention shift).
    start = ds[0][keys.TRACKS][0, 0].numpy()  # (n 2)
    static = np.arange(N) != k
    assert np.abs(unnormalise(start[static], (128, 128)) - unnormalise(ours[static], (128, 128))).max() <= 0.5 + 1e-4


def test_other_orientations_do_not_line_up_and_are_refused(tmp_path):
    folder, tracks, _, _ = _authors_libero(tmp_path)
    # A 180 degree rotation mirrors the frame left to right against the authors' tracks; the
    # default is theirs, the true view.
    upright = LiberoReader(folder / "pick_up_the_dot_demo.hdf5", views=("agentview",))
    rotated = LiberoReader(folder / "pick_up_the_dot_demo.hdf5", views=("agentview",), orientation="rotate180")
    ref = upright.refs()[0]
    np.testing.assert_array_equal(rotated.frames(ref, "agentview", 0), upright.frames(ref, "agentview", 0)[:, ::-1])
    cfg = DataConfig(
        source="libero",
        data=str(folder),
        tracks=str(tracks),
        views=["agentview"],
        val_fraction=0.0,
        orientation="rotate180",
    )
    with pytest.raises(DataError, match="flip_vertical"):
        WindowDataset(cfg, "all", fields=(keys.TRACKS, keys.IMAGES))


def test_reference_layout_round_trips_exactly(tmp_path):
    _, _, file, xy = _authors_libero(tmp_path)
    # The authors' file -> ours -> written back in their layout: the same values.
    tracks, vis = read_tracks(file, image_size=(128, 128))["agentview"]
    back = tmp_path / "back.hdf5"
    write_tracks(
        back, {"agentview": (unnormalise(tracks, (128, 128)), vis)}, {"image_size": [128, 128]}, layout="reference"
    )
    with h5py.File(back, "r") as f:
        np.testing.assert_allclose(f["root/agentview/tracks"][()], xy, atol=1e-4)
    # Ours -> their layout -> read: the same internal tracks.
    rng = np.random.default_rng(0)
    rc = rng.uniform(0, 128, (3, 16, N, 2)).astype(np.float32)
    flags = rng.random((3, 16, N)) > 0.5
    out = tmp_path / "ours_as_reference.hdf5"
    write_tracks(out, {"agentview": (rc, flags)}, {"image_size": [128, 128]}, layout="reference")
    with h5py.File(out, "r") as f:  # on disk: column-major, CoTracker pixels
        disk = f["root/agentview/tracks"][()]
        np.testing.assert_allclose(disk[:, :, 7 * S + 5], rc[:, :, 5 * S + 7, ::-1] - 0.5, atol=1e-5)
    got, got_vis = read_tracks(out, image_size=(128, 128))["agentview"]
    np.testing.assert_allclose(unnormalise(got, (128, 128)), rc, atol=1e-4)
    np.testing.assert_array_equal(got_vis, flags)


# ---------------------------------------------------------------------- image encoder input
def test_encoder_input_convention_follows_the_weights():
    pytest.importorskip("torchvision")
    from amplify_wm.models.encoders import ResNet18Tokens, preprocess_images, resolve_input_convention

    assert resolve_input_convention("imagenet") == "imagenet"
    assert resolve_input_convention("timm") == "unit"  # the reference: [0, 1], no mean/std
    assert resolve_input_convention("none") == "unit"
    assert resolve_input_convention("none", "imagenet") == "imagenet"
    assert ResNet18Tokens("none").convention == "unit"
    images = torch.randint(0, 256, (2, 1, 128, 128, 3), dtype=torch.uint8)
    unit = preprocess_images(images, 224, "unit")
    plain = torch.nn.functional.interpolate(
        images[:, 0].permute(0, 3, 1, 2).float() / 255, size=(224, 224), mode="bilinear", align_corners=False
    )  # no antialiasing
    torch.testing.assert_close(unit, plain)
    assert 0 <= float(unit.min()) and float(unit.max()) <= 1
    net = preprocess_images(images, 224, "imagenet")
    assert float(net.min()) < -1  # ImageNet mean/std
    with pytest.raises(ValueError, match="convention"):
        resolve_input_convention("none", "bgr")


def test_timm_weights_load_from_a_local_file_and_are_refused_when_absent(tmp_path):
    pytest.importorskip("torchvision")
    from safetensors.torch import save_file
    from torchvision.models import resnet18

    from amplify_wm.models.encoders import ResNet18Tokens, WeightsUnavailable

    torch.manual_seed(0)
    state = resnet18(weights=None).state_dict()  # timm's ResNet-18 uses torchvision's tensor names
    save_file({k: v.contiguous() for k, v in state.items()}, tmp_path / "model.safetensors")
    enc = ResNet18Tokens("timm", weights_path=str(tmp_path / "model.safetensors"))
    assert torch.equal(enc.trunk[0].weight, state["conv1.weight"])
    assert enc.convention == "unit"
    with pytest.raises(WeightsUnavailable, match="timm"):
        ResNet18Tokens("timm", weights_path=str(tmp_path / "absent.safetensors"))


# ---------------------------------------------------------------------- errors
def test_a_bug_keeps_its_traceback_while_a_data_error_is_one_line(monkeypatch, capsys):
    from amplify_wm import cli

    def data_problem(cmd, cfg, ext=None):
        raise DataError("demo_3.hdf5: missing key 'root'")

    monkeypatch.setattr(cli, "_dispatch", data_problem)
    assert cli.main(["tracks"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: demo_3.hdf5: missing key 'root'"]

    def bug(cmd, cfg, ext=None):
        raise ValueError("an internal invariant broke")  # a plain ValueError inside the library is a bug

    monkeypatch.setattr(cli, "_dispatch", bug)
    with pytest.raises(ValueError, match="internal invariant"):
        cli.main(["tracks"])


def test_a_data_loader_workers_error_is_unwrapped_to_its_message():
    from amplify_wm.errors import one_line

    wrapped = DataError(
        "Caught DataError in DataLoader worker process 0.\nOriginal Traceback (most recent call last):\n"
        '  File "x.py", line 1, in f\namplify_wm.data.reader.DataError: demo_0.hdf5: NaN values'
    )
    assert one_line(wrapped) == "demo_0.hdf5: NaN values"


def test_the_error_is_the_last_thing_printed_after_the_progress_bar(mw_data, mw_tracks, tmp_path, capsys):
    """A NaN in the tracks stops training: the bar is closed first, the one-line error comes last."""
    import shutil

    from amplify_wm.cli import main

    tracks = tmp_path / "tracks"
    shutil.copytree(mw_tracks, tracks)
    for file in sorted(tracks.rglob("*.hdf5")):
        with h5py.File(file, "r+") as f:
            data = f["root/corner/tracks"]
            bad = data[()]
            bad[:, 3] = np.nan  # step 3 of every window
            data[...] = bad
    args = [
        "train",
        "tokenizer",
        "--config",
        "configs/tokenizer/tiny.yaml",
        "--data.data",
        str(mw_data),
        "--data.tracks",
        str(tracks),
        "--data.val_fraction",
        "0",
        "--train.steps",
        "3",
        "--train.batch_size",
        "2",
        "--train.num_workers",
        "0",
        "--train.tracker",
        "none",
        "--out_dir",
        str(tmp_path / "run"),
    ]
    assert main(args) == 2
    err = capsys.readouterr().err
    last = err.rstrip().splitlines()[-1]
    assert last.startswith("error: ") and "NaN" in last, err[-500:]
    assert "\r" not in last and "train" not in last.split("error: ")[0]  # not glued to a bar redraw
    assert not (tmp_path / "run" / "model").exists()


def test_paper_presets_follow_the_reference_optimisation():
    from amplify_wm.cli import COMMANDS
    from amplify_wm.config import load_config

    for stage, clip in (("tokenizer", None), ("forward", 1.0), ("regressor", 1.0)):
        cfg = load_config(COMMANDS[("train", stage)], f"configs/{stage}/paper.yaml", [])
        t = cfg.train
        assert t.batch_size * t.grad_accum == 256, stage  # total batch 256 on one process
        assert (tuple(t.betas), t.weight_decay, t.schedule, t.lr) == ((0.9, 0.95), 0.0, "constant", 1e-4), stage
        assert t.clip_grad == clip, stage
    from amplify_wm.commands.tokenizer import with_view_names

    tok = with_view_names(load_config(COMMANDS[("train", "tokenizer")], "configs/tokenizer/paper.yaml", [])).model
    assert dict(zip(tok.views, tok.weights)) == pytest.approx({"agentview": 0.9, "eye_in_hand": 0.1})
    fwd = load_config(COMMANDS[("train", "forward")], "configs/forward/paper.yaml", []).model
    assert fwd.code_inputs == "tokenizer"


def test_json_of_the_view_weights_round_trips_through_a_checkpoint(tmp_path):
    cfg = TokenizerConfig(
        num_views=2,
        num_points=6,
        hidden=16,
        heads=2,
        views=["corner", "corner2"],
        view_weights={"corner": 3.0, "corner2": 1.0},
    )
    MotionTokenizer(cfg).save_pretrained(tmp_path / "m")
    saved = json.loads((tmp_path / "m" / "config.json").read_text())["config"]
    assert saved["view_weights"] == {"corner": 3.0, "corner2": 1.0}
    back = MotionTokenizer.from_pretrained(tmp_path / "m")
    assert back.view_weights.tolist() == pytest.approx([0.75, 0.25])


def test_tracking_libero_records_its_orientation_and_writes_either_layout(tmp_path):
    from amplify_wm.tracks.io import read_track_attrs
    from amplify_wm.tracks.preprocess import TracksConfig, run_tracks

    folder, _, _, _ = _authors_libero(tmp_path)
    read = {}
    for layout in ("amplify_wm", "reference"):
        out = tmp_path / f"ours_{layout}"
        run_tracks(
            TracksConfig(
                source="libero",
                data=str(folder),
                out_dir=str(out),
                tracker="opencv",
                views=["agentview"],
                orientation="flip_vertical",
                layout=layout,
                workers=1,
            )
        )
        file = next(out.rglob("demo_0.hdf5"))
        attrs = read_track_attrs(file)
        assert attrs["orientation"] == "flip_vertical" and attrs["layout"] == layout
        cfg = DataConfig(source="libero", data=str(folder), tracks=str(out), views=["agentview"], val_fraction=0.0)
        ds = WindowDataset(cfg, "all", fields=(keys.TRACKS,))
        assert ds.orientation == "flip_vertical"
        read[layout] = torch.stack([ds[i][keys.TRACKS] for i in range(len(ds))])
    torch.testing.assert_close(read["amplify_wm"], read["reference"], atol=1e-5, rtol=0)
