"""The scripts in examples/ run as documented, on tiny seeded models and the tiny Meta-World dataset.

Each example's ``main(argv)`` is called with the arguments a user would type and its printed JSON
line is checked (shapes, ranges, the written file read back); one runs as a subprocess, as a user
starts it. The models are the policy and video tests' tiny seeded stages (``policy_stages``,
``test_video.stack``): what is tested is the wiring of the public API, not model quality.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from PIL import Image

sys.path.insert(0, str(Path(__file__).parent))  # the tiny stages helpers beside this file

from policy_stages import make_stages  # noqa: E402
from test_video import stack  # noqa: E402, F401  (the tiny tokenizer / forward / video model fixture)

ROOT = Path(__file__).parent.parent
EXAMPLES = ROOT / "examples"


def run_example(name: str, argv: list, capsys) -> dict:
    """Import examples/<name>.py, call its main(argv), return the JSON line it printed."""
    spec = importlib.util.spec_from_file_location(f"example_{name}", EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    returned = module.main([str(a) for a in argv])
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert printed == json.loads(json.dumps(returned))  # what it prints is what it returns
    return printed


def first_frame(mw_data: Path, task: str = "button-press", camera: str = "corner", frames: int = 1) -> np.ndarray:
    with h5py.File(mw_data / f"{task}.hdf5", "r") as f:
        return f[f"data/demo_0/obs/{camera}_rgb"][:frames]  # (t H W 3) uint8


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    from policy import save_bundle

    root = tmp_path_factory.mktemp("examples")
    st = make_stages(root / "stages")
    return save_bundle(root / "bundle", st["tokenizer"], st["forward"], st["inverse"]), st


# ---------------------------------------------------------------------- exports
@pytest.mark.parametrize("package", ["amplify_wm", "policy", "video_diffusion"])
def test_every_exported_name_resolves(package):
    module = importlib.import_module(package)
    for name in module.__all__:
        assert getattr(module, name) is not None, name
        assert name in dir(module)
    with pytest.raises(AttributeError, match="no attribute"):
        module.not_a_name  # noqa: B018


def test_the_temporal_ensembler_is_exported_from_the_policy_package():
    import policy
    from policy.ensemble import TemporalEnsembler

    assert policy.TemporalEnsembler is TemporalEnsembler and "TemporalEnsembler" in policy.__all__


# ---------------------------------------------------------------------- a. policy in Meta-World
def test_run_policy_acts_in_metaworld(bundle, tmp_path, capsys):
    out = run_example("run_policy", ["--policy", bundle[0], "--task", "button-press", "--steps", 6], capsys)
    assert out["cameras"] == ["corner"] and out["instruction"] == "press the button"
    from policy import episode_seeds

    assert out["seed"] == episode_seeds(9, "button-press", 1)[0]  # the evaluation protocol's first seed
    assert out["steps"] == 6 or out["success"]  # an untrained policy stops at the step limit
    assert out["action_shape"] == [out["steps"], 4]
    assert -1.0 <= out["action_min"] <= out["action_max"] <= 1.0  # Meta-World's action range
    assert out["tracks_shape"] == [1, 1, 16, 400, 2]  # (b v t n 2): the latest plan, decoded


# ---------------------------------------------------------------------- b. tracks from an image
def test_predict_tracks_plans_and_draws_like_the_command(bundle, mw_data, tmp_path, capsys):
    from amplify_wm.commands.forward import PredictTracksConfig, predict_tracks

    st = bundle[1]
    image = tmp_path / "frame.png"
    Image.fromarray(first_frame(mw_data)[0]).save(image)
    out = run_example(
        "predict_tracks",
        [
            "--forward",
            st["forward"],
            "--image",
            image,
            "--prompt",
            "press the button",
            "--out",
            tmp_path / "plan.png",
            "--cache_dir",
            tmp_path,
        ],
        capsys,
    )
    assert len(out["codes"]) == 15 and all(0 <= c < 1920 for c in out["codes"])  # FSQ [8, 8, 6, 5]
    assert out["tracks_shape"] == [16, 400, 2]
    # Decoding starts at the grid (±0.95) and moves each point at most 7 px per step (the 15 x 15
    # class window): an untrained tokenizer's plan can leave the frame, but no further than that.
    bound = 0.95 + 15 * 7 / 64
    assert -bound <= out["tracks_min"] < out["tracks_max"] <= bound
    with Image.open(out["out"]) as drawn:
        assert drawn.size == (384, 384) and drawn.mode == "RGB"  # 128 px x scale 3
    command = predict_tracks(
        PredictTracksConfig(
            checkpoint=str(st["forward"]),
            image=str(image),
            prompt="press the button",
            out=str(tmp_path / "cmd.png"),
            cache_dir=str(tmp_path),
            device="cpu",
        )
    )
    assert command["codes"] == out["codes"]  # greedy: the command and the example plan alike


# ---------------------------------------------------------------------- c. video from a first frame
def test_generate_video_writes_the_frames_it_reports(stack, tmp_path, capsys):  # noqa: F811
    out = run_example(
        "generate_video",
        [
            "--video",
            stack["video"],
            "--forward",
            stack["forward"],
            "--image",
            stack["root"] / "first.png",
            "--prompt",
            "open the door",
            "--out",
            tmp_path / "clip.gif",
            "--segments",
            2,
            "--steps",
            2,
            "--cache_dir",
            tmp_path,
            "--device",
            "cpu",
        ],
        capsys,
    )
    assert Path(out["out"]).is_file()
    assert out["frames"] == 1 + 2 * 3  # the first frame, then 3 generated frames per segment (TINY)
    assert out["size"] == [32, 32]  # 16 px frames x scale 2
    assert len(out["codes"]) == 2 and all(len(c) == 15 for c in out["codes"])


# ---------------------------------------------------------------------- d. metrics
def test_score_metrics_runs_as_a_script(mw_data, mw_tracks, tmp_path):
    from amplify_wm.tracks.viz import write_video
    from video_diffusion.metrics import ALEXNET_FILE

    real = write_video(first_frame(mw_data, frames=6), tmp_path / "real.gif")
    track_file = mw_tracks / "metaworld" / "button-press_demo" / "demo_0.hdf5"
    missing = tmp_path / ALEXNET_FILE  # absent whatever this machine's torch cache holds
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run(
        [
            sys.executable,
            str(EXAMPLES / "score_metrics.py"),
            "--tracks",
            str(track_file),
            "--view",
            "corner",
            "--video",
            str(real),
            "--pred",
            str(real),
            "--lpips_weights",
            str(missing),
        ],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    tracks, video = out["tracks"], out["video"]
    with h5py.File(mw_data / "button-press.hdf5", "r") as f:
        assert tracks["windows"] == len(f["data/demo_0/obs/corner_rgb"])  # one window per frame
    assert 0 < tracks["moving_share"] < 1
    # Zero motion is exact on the static points and at t = 0, so it scores worse on the moving points.
    all_pts, moving = tracks["zero_motion_all"], tracks["zero_motion_moving"]
    assert moving["pixel_accuracy"] < all_pts["pixel_accuracy"] <= 1 and 0 <= all_pts["mse"] < moving["mse"]
    assert 0 <= moving["delta_auc"] < all_pts["delta_auc"] <= 1
    assert video["size"] == [128, 128] and video["frames"] >= 2
    still = video["first_frame_repeated"]
    assert math.isfinite(still["psnr"]) and still["psnr"] > 0 and 0 < still["ssim"] < 1
    assert video["pred"]["psnr"] == math.inf and video["pred"]["ssim"] == pytest.approx(1.0)  # identical frames
    assert still["lpips"] is None and ALEXNET_FILE in video["lpips_unavailable"]  # unavailable, never faked


# ---------------------------------------------------------------------- LIBERO missing
def test_eval_libero_names_what_is_missing_before_loading_anything(monkeypatch, tmp_path, capsys):
    """Without LIBERO the example stops before any environment is made, naming the install; the real
    environment is tested in test_libero.py, the evaluator's logic in test_rollouts.py."""
    from policy.libero_eval import LiberoUnavailable

    argv = ["--policy", tmp_path / "no_bundle", "--suite", "libero_10"]  # not read: LIBERO is checked first
    monkeypatch.setitem(sys.modules, "libero", None)  # absent, whatever is installed
    with pytest.raises(LiberoUnavailable, match=r"pip install -e \"\.\[libero\]\""):
        run_example("eval_libero", argv, capsys)


# ---------------------------------------------------------------------- the guide's commands
def guide_commands() -> list[list[str]]:
    """Every `amplify-wm ...` (or `-m amplify_wm.cli ...`) command line of docs/GUIDE.md's bash blocks."""
    import re
    import shlex

    text = (ROOT / "docs" / "GUIDE.md").read_text()
    out = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            tokens = shlex.split(line, comments=True)
            for start in ("amplify-wm", "amplify_wm.cli"):
                if start in tokens:
                    out.append(tokens[tokens.index(start) + 1 :])
    return out


def test_every_command_and_field_in_the_guide_exists(capsys):
    from amplify_wm.cli import _commands, main
    from amplify_wm.config import _field_type

    commands = guide_commands()
    assert len(commands) >= 10
    for argv in commands:
        words = [t for t in argv[: next((i for i, t in enumerate(argv) if t.startswith("--")), len(argv))]]
        assert main([*words, "--help"]) == 0, words
        fields = json.loads(capsys.readouterr().out.split("fields (dotted overrides):", 1)[1])
        for key in (t[2:] for t in argv if t.startswith("--") and t not in ("--config", "--resume")):
            node = fields
            for part in key.split("."):
                if node is None:  # a config section that is null by default (e.g. eval policy's libero)
                    _field_type(_commands()[0][tuple(words)], key)  # raises ConfigError for an unknown key
                    break
                assert isinstance(node, dict) and part in node, f"amplify-wm {' '.join(words)}: no field --{key}"
                node = node[part]
