"""Bad input is a clear error (DataError / ConfigError, or CLI exit code 2 with the message on
stderr) and leaves no half-written output."""

from __future__ import annotations

import json
import os
import shutil
import sys
import types

import h5py
import pytest

from amplify_wm.cli import main
from amplify_wm.config import load_config
from amplify_wm.data.metaworld import MetaWorldReader
from amplify_wm.data.reader import DataError
from amplify_wm.sim.record import MetaWorldDataConfig, generate_dataset
from amplify_wm.tracks.preprocess import TracksConfig


def _outputs(folder) -> list[str]:
    """Track / demo files and temporaries under ``folder`` (none when it does not exist)."""
    if not folder.exists():
        return []
    return sorted(str(p.relative_to(folder)) for pat in ("*.hdf5", "*.partial") for p in folder.rglob(pat))


def _record_one_demo(out, cameras: str) -> int:
    """`amplify-wm data metaworld`: one button-press demo on ``cameras``, one worker, into ``out``."""
    args = ["--tasks", "[button-press]", "--cameras", cameras, "--episodes", "1", "--workers", "1"]
    return main(["data", "metaworld", *args, "--out_dir", str(out)])


def _tracks(data, out, *extra) -> list[str]:
    return ["tracks", "--data", str(data), "--out_dir", str(out), "--workers", "1", *extra]


@pytest.fixture
def mw_copy(mw_data, tmp_path):
    dst = tmp_path / "data"
    shutil.copytree(mw_data, dst)
    return dst


@pytest.fixture(scope="module")
def no_sim_data(tmp_path_factory):
    """One task x 1 episode recorded without simulator state."""
    out = tmp_path_factory.mktemp("nosim") / "metaworld"
    generate_dataset(
        MetaWorldDataConfig(out_dir=str(out), tasks=["button-press"], episodes=1, record_sim=False, workers=1)
    )
    return out


# ---------------------------------------------------------------------- damaged files


def test_truncated_file_reader_names_the_file(mw_copy):
    path = mw_copy / "door-open.hdf5"
    size = path.stat().st_size
    with open(path, "r+b") as f:
        f.truncate(size // 2)
    with pytest.raises(DataError, match=r"door-open\.hdf5"):
        reader = MetaWorldReader(mw_copy)
        for ref in reader.refs():
            reader.load(ref, with_sim=True)


def test_truncated_file_tracks_cli_exits_2_and_writes_nothing(mw_copy, tmp_path, capsys):
    path = mw_copy / "door-open.hdf5"
    with open(path, "r+b") as f:
        f.truncate(path.stat().st_size // 2)
    out = tmp_path / "tracks"
    assert main(_tracks(mw_copy, out, "--tracker", "sim")) == 2
    err = capsys.readouterr().err
    assert "door-open.hdf5" in err
    assert _outputs(out) == []


def test_missing_key_is_named(mw_copy):
    path = mw_copy / "button-press.hdf5"
    with h5py.File(path, "r+") as f:
        del f["data/demo_0/obs/proprio"]
    reader = MetaWorldReader(path)
    (ref,) = reader.refs()
    with pytest.raises(DataError, match=r"button-press\.hdf5: missing key 'proprio' in '/data/demo_0/obs'"):
        reader.load(ref)
    reader.close()


def test_missing_camera_frames_are_named(mw_copy):
    path = mw_copy / "button-press.hdf5"
    with h5py.File(path, "r+") as f:
        del f["data/demo_0/obs/corner2_rgb"]
    reader = MetaWorldReader(path)
    with pytest.raises(DataError, match="missing key 'corner2_rgb'"):
        reader.load(reader.refs()[0])
    reader.close()


# ---------------------------------------------------------------------- unknown names


def test_unknown_task_exits_2_naming_it(tmp_path, capsys):
    out = tmp_path / "data"
    assert main(["data", "metaworld", "--tasks", "[door-opn]", "--out_dir", str(out)]) == 2
    err = capsys.readouterr().err
    assert "door-opn" in err and "door-open" in err  # names it and lists what exists
    assert _outputs(out) == []


def test_unknown_camera_exits_2_and_writes_no_task_file(tmp_path, capsys):
    out = tmp_path / "data"
    assert _record_one_demo(out, "[cornr]") == 2
    err = capsys.readouterr().err
    assert "cornr" in err and "corner" in err
    assert _outputs(out) == []


# ---------------------------------------------------------------------- image size


def test_reader_rejects_other_image_size(mw_data):
    reader = MetaWorldReader(mw_data, image_size=(64, 64))
    with pytest.raises(DataError, match=r"\(128, 128\).*image_size \(64, 64\)"):
        reader.load(reader.refs()[0])
    reader.close()
    ok = MetaWorldReader(mw_data, image_size=(128, 128))  # the right size passes
    assert ok.load(ok.refs()[0])["images"]["corner"].shape[1:3] == (128, 128)
    ok.close()


def test_tracks_cli_rejects_other_image_size(mw_data, tmp_path, capsys):
    out = tmp_path / "tracks"
    assert main(_tracks(mw_data, out, "--tracker", "sim", "--image_size", "[64, 64]")) == 2
    err = capsys.readouterr().err
    assert "image_size" in err and "(64, 64)" in err
    assert _outputs(out) == []


# ---------------------------------------------------------------------- trackers


def test_sim_tracker_without_sim_state(no_sim_data, tmp_path, capsys):
    with h5py.File(no_sim_data / "button-press.hdf5", "r") as f:
        assert "sim" not in f["data/demo_0"] and not bool(f["data"].attrs["has_sim"])
    reader = MetaWorldReader(no_sim_data)
    reader.load(reader.refs()[0])  # the demo itself is fine
    with pytest.raises(DataError, match="record_sim"):
        reader.load(reader.refs()[0], with_sim=True)
    reader.close()

    out = tmp_path / "tracks"
    assert main(_tracks(no_sim_data, out, "--tracker", "sim")) == 2
    err = capsys.readouterr().err
    assert "sim" in err and "record_sim" in err
    assert _outputs(out) == []


def test_cotracker_package_absent(mw_data, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "cotracker", None)  # import fails even where it is installed
    monkeypatch.setitem(sys.modules, "cotracker.predictor", None)
    out = tmp_path / "tracks"
    assert main(_tracks(mw_data, out, "--tracker", "cotracker", "--cotracker.checkpoint", "x.pth")) == 2
    err = capsys.readouterr().err
    assert "cotracker package" in err and "facebookresearch/co-tracker" in err
    assert _outputs(out) == []


def _fake_cotracker(monkeypatch):
    pkg = types.ModuleType("cotracker")
    predictor = types.ModuleType("cotracker.predictor")

    class CoTrackerPredictor:  # never reached: the checkpoint check comes first
        def __init__(self, *a, **k):
            raise AssertionError("CoTrackerPredictor built without a checkpoint")

    predictor.CoTrackerPredictor = CoTrackerPredictor
    pkg.predictor = predictor
    monkeypatch.setitem(sys.modules, "cotracker", pkg)
    monkeypatch.setitem(sys.modules, "cotracker.predictor", predictor)


def test_cotracker_missing_checkpoint_names_the_path(mw_data, tmp_path, monkeypatch, capsys):
    _fake_cotracker(monkeypatch)
    ckpt = tmp_path / "weights" / "scaled_offline.pth"
    out = tmp_path / "tracks"
    assert main(_tracks(mw_data, out, "--tracker", "cotracker", "--cotracker.checkpoint", str(ckpt))) == 2
    err = capsys.readouterr().err
    assert str(ckpt) in err and "not found" in err
    assert _outputs(out) == []


def test_cotracker_without_checkpoint_says_how_to_pass_one(mw_data, tmp_path, monkeypatch, capsys):
    _fake_cotracker(monkeypatch)
    out = tmp_path / "tracks"
    assert main(_tracks(mw_data, out, "--tracker", "cotracker")) == 2
    assert "--cotracker.checkpoint" in capsys.readouterr().err
    assert _outputs(out) == []


# ---------------------------------------------------------------------- stale outputs


def test_track_file_made_with_other_settings(mw_data, tmp_path, capsys):
    out = tmp_path / "tracks"
    base = _tracks(mw_data, out, "--tracker", "opencv", "--limit", "1", "--views", "[corner]")
    assert main(base) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["tracked"] == 1
    (track_file,) = [out / p for p in _outputs(out)]
    before = (track_file.stat().st_mtime_ns, track_file.read_bytes())

    # Same settings: the finished file is reused.
    assert main(base) == 0
    again = json.loads(capsys.readouterr().out)
    assert (again["tracked"], again["skipped"]) == (0, 1)

    # Other settings: refused, with the way out, and the file is left as it was.
    assert main([*base, "--opencv.method", "lk"]) == 2
    err = capsys.readouterr().err
    assert str(track_file) in err and "--overwrite" in err and "'lk'" in err
    assert (track_file.stat().st_mtime_ns, track_file.read_bytes()) == before
    assert _outputs(out) == [str(track_file.relative_to(out))]
    # The resolved config beside the files still describes them.
    assert load_config(TracksConfig, out / "tracks_config_opencv.yaml").opencv.method == "dis"


def test_existing_task_file_made_with_other_settings(mw_copy, tmp_path, capsys):
    # Only the file check runs: the settings differ, so nothing is recorded.
    before = {p.name: os.stat(p).st_mtime_ns for p in mw_copy.glob("*.hdf5")}
    saved = load_config(MetaWorldDataConfig, mw_copy / "data_config.yaml")
    assert _record_one_demo(mw_copy, "[corner]") == 2
    err = capsys.readouterr().err
    assert "button-press.hdf5" in err and "--overwrite" in err
    assert {p.name: os.stat(p).st_mtime_ns for p in mw_copy.glob("*.hdf5")} == before
    # The resolved config beside the files still describes them.
    assert load_config(MetaWorldDataConfig, mw_copy / "data_config.yaml") == saved
