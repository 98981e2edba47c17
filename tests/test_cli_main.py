"""End-to-end: the main job on tiny data writes a dataset, tracks from both trackers, the report
and a GIF; the viz command draws a chosen demo."""

from __future__ import annotations

import json

import imageio.v3 as iio

from amplify_wm.cli import main


def test_main_job_end_to_end(tmp_path, capsys):
    root = tmp_path / "run"
    code = main([
        "run", "--data.tasks", "[button-press]", "--data.episodes", "1", "--data.workers", "1",
        "--data.out_dir", str(root / "data"), "--tracks.out_dir", str(root / "tracks"),
        "--tracks.workers", "1", "--report", str(root / "report.json"), "--gif", str(root / "t.gif"),
    ])  # fmt: skip
    assert code == 0, capsys.readouterr().err
    report = json.loads((root / "report.json").read_text())
    assert set(report["metrics"]) == {"opencv", "zero_motion"}
    for m in report["metrics"].values():
        assert 0 <= m["pixel_accuracy"] <= 1 and 0 <= m["delta_auc"] <= 1 and m["mse"] >= 0
    assert report["generation"]["episodes_recorded"] == 1
    assert sorted(p.parent.parent.parent.name for p in (root / "tracks").rglob("demo_0.hdf5")) == ["opencv", "sim"]
    frames = iio.imread(root / "t.gif", index=None)
    assert frames.shape[0] > 5 and frames.shape[2] > 2 * 128 * 3  # two panels at scale 3
    assert (root / "main_config.yaml").is_file()

    # The viz command on the same data, static points hidden, as MP4.
    out = root / "one.mp4"
    code = main(["viz", "tracks", "--data", str(root / "data"), "--tracks", f"[{root / 'tracks' / 'sim'}]",
                 "--out", str(out), "--hide_static", "true"])  # fmt: skip
    assert code == 0 and out.stat().st_size > 0
