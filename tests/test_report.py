"""The run report (``amplify_wm.report``): one self-contained HTML file, its Markdown twin, and the
headless-browser check that every figure in it really loads."""

from __future__ import annotations

import base64
import importlib.util
import logging
import re
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from conftest import skip_or_fail_under_ci
from PIL import Image

from amplify_wm import report
from amplify_wm.report import (
    BrowserUnavailable,
    Figure,
    Section,
    Table,
    check_report_in_browser,
    environment_versions,
    find_browser,
    format_cell,
    write_report,
)

SCRIPT = Path(__file__).resolve().parent.parent / "scripts" / "check_report.py"
BROKEN_MEDIA = (
    '<img src="data:image/png;base64,' + base64.b64encode(b"not a png at all").decode() + '">'
    '<video muted><source src="data:video/webm;base64,'
    + base64.b64encode(b"garbage").decode()
    + '" type="video/webm"></video>'
)


def _frames(n: int, height: int = 24, width: int = 32, seed: int = 0) -> np.ndarray:  # (n H W 3) uint8
    return np.random.default_rng(seed).integers(0, 256, (n, height, width, 3), dtype=np.uint8)


def _video(path: Path, fourcc: str) -> Path:
    frames = _frames(6)
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 10, (frames.shape[2], frames.shape[1]))
    assert writer.isOpened(), f"OpenCV cannot write {fourcc} to {path}"
    for frame in frames:
        writer.write(frame)
    writer.release()
    return path


@pytest.fixture
def media(tmp_path) -> dict[str, Path]:
    """A PNG, an animated GIF and a VP8 WebM in tmp_path/media."""
    folder = tmp_path / "media"
    folder.mkdir()
    Image.fromarray(_frames(1)[0]).save(folder / "curve.png")
    gif = [Image.fromarray(f) for f in _frames(4, seed=1)]
    gif[0].save(folder / "tracks.gif", save_all=True, append_images=gif[1:], duration=100, loop=0)
    return {"png": folder / "curve.png", "gif": folder / "tracks.gif", "webm": _video(folder / "rollout.webm", "VP80")}


def _sections(media: dict[str, Path], videos: bool = False) -> list[Section]:
    figures = [Figure(media["png"], "learning curve"), Figure(media["gif"], "predicted tracks")]
    if videos:
        figures.append(Figure(media["webm"], "rollout"))
    table = Table(
        ["task", "success", "loss"],
        [["door-open", 0.8333333, 1.23456e-5], ["button-press", 1, None]],
        caption="evaluation",
    )
    return [
        Section(
            "Forward model",
            text=["Trained with `lr=1e-4` <b>not bold</b> & more."],
            tables=[table],
            figures=figures,
            code={"forward.yaml": "model:\n  layers: 2\n"},
        ),
        Section("Notes", text=["Nothing else."]),
    ]


def test_html_is_self_contained(media, tmp_path):
    out = write_report(tmp_path / "out", "Main job", _sections(media), intro=["All stages on tiny data."])
    page = Path(out["html"]).read_text()
    assert out["figures"] == 2 and out["bytes"] == len(page.encode())

    # Every figure is embedded byte for byte; nothing is fetched from elsewhere.
    assert "data:image/png;base64," + base64.b64encode(media["png"].read_bytes()).decode() in page
    assert "data:image/gif;base64," + base64.b64encode(media["gif"].read_bytes()).decode() in page
    sources = re.findall(r'(?:src|href)="([^"]*)"', page)
    assert sources and all(s.startswith(("data:", "#")) for s in sources), sources
    assert "http://" not in page and "https://" not in page and "file:" not in page and "<link" not in page

    # Text escaped, inline code marked up, table cells formatted, code collapsed.
    assert "<code>lr=1e-4</code> &lt;b&gt;not bold&lt;/b&gt; &amp; more." in page
    for cell in ("<th>success</th>", "<td>door-open</td>", "<td>0.8333</td>", "<td>1.235e-05</td>", "<td>–</td>"):
        assert cell in page
    assert "<details><summary>forward.yaml</summary><pre><code>model:\n  layers: 2\n</code></pre></details>" in page
    assert "<figcaption>predicted tracks</figcaption>" in page

    # The contents link to every section, the Versions section (appended) included.
    anchors = re.findall(r'<a href="#([^"]+)">([^<]+)</a>', page)
    assert [title for _, title in anchors] == ["Forward model", "Notes", "Versions"]
    assert all(f'<section id="{a}">' in page for a, _ in anchors)
    assert f"<td>torch</td><td>{environment_versions()['torch']}</td>" in page


def test_markdown_links_copies_of_the_figures(media, tmp_path):
    out = write_report(tmp_path / "out", "Main job", _sections(media))
    text = Path(out["markdown"]).read_text()
    links = re.findall(r"\]\(([^)#]+)\)", text)
    assert len(links) == 2 and all(link.startswith("report_files/") for link in links)
    copies = [Path(out["markdown"]).parent / link for link in links]
    assert [c.read_bytes() for c in copies] == [media["png"].read_bytes(), media["gif"].read_bytes()]
    assert "| door-open | 0.8333 | 1.235e-05 |" in text and "| button-press | 1 | – |" in text
    assert "&lt;b&gt;not bold&lt;/b&gt; &amp; more." in text and "`lr=1e-4`" in text
    assert "## Versions" in text and "[Versions](#versions)" in text

    # A later report with fewer figures leaves no stale copies behind.
    write_report(tmp_path / "out", "Main job", [Section("Only", figures=[Figure(media["gif"])])])
    assert [p.name for p in (tmp_path / "out" / "report_files").iterdir()] == ["01_tracks.gif"]


def test_missing_figure_writes_nothing(media, tmp_path):
    sections = _sections(media) + [Section("Rollouts", figures=[Figure(tmp_path / "gone.gif")])]
    with pytest.raises(FileNotFoundError, match=r"'Rollouts'.*gone\.gif"):
        write_report(tmp_path / "fresh", "Main job", sections)
    assert not (tmp_path / "fresh").exists()

    # Nor does it replace (or half-replace) an earlier report.
    first = write_report(tmp_path / "out", "First", _sections(media))
    before = {p: p.read_bytes() for p in (tmp_path / "out").rglob("*") if p.is_file()}
    with pytest.raises(FileNotFoundError):
        write_report(tmp_path / "out", "Second", sections)
    assert {p: p.read_bytes() for p in (tmp_path / "out").rglob("*") if p.is_file()} == before
    assert "First" in Path(first["html"]).read_text()


def test_bad_content_is_rejected():
    with pytest.raises(ValueError, match="row 1 has 1 cells, expected 2"):
        Table(["a", "b"], [[1, 2], [3]])
    with pytest.raises(ValueError, match=r"'\.pdf'"):
        Figure("plot.pdf")
    with pytest.raises(TypeError, match="text must be a list of str"):
        Section("Oops", text="one paragraph, not a list")
    with pytest.raises(TypeError, match=r"figures\[0\] must be a Figure"):
        Section("Oops", figures=["plot.png"])


def test_cell_format():
    assert [format_cell(v) for v in (None, 3, True, 0.1234567, 1234567.0, np.float32(0.5), "x")] == [
        "–",
        "3",
        "True",
        "0.1235",
        "1.235e+06",
        "0.5",
        "x",
    ]


def test_environment_versions(monkeypatch):
    monkeypatch.setattr(report, "VERSION_PACKAGES", ("numpy", "no-such-package-here"))
    versions = environment_versions()
    assert versions["numpy"] == np.__version__ and versions["no-such-package-here"] is None
    assert versions["amplify-wm"] is not None and versions["python"]
    commit = versions["git_commit"]
    assert commit is None or re.fullmatch(r"[0-9a-f]{40}", commit)


def test_mp4v_video_warns(media, tmp_path, caplog):
    mp4v = _video(tmp_path / "rollout.mp4", "mp4v")
    with caplog.at_level(logging.WARNING, logger="amplify_wm.report"):
        write_report(tmp_path / "out", "Main job", [Section("Rollouts", figures=[Figure(mp4v)])])
    assert "rollout.mp4 is MPEG-4 Part 2 (mp4v)" in caplog.text


def test_no_browser_is_a_clear_error(tmp_path, monkeypatch):
    monkeypatch.delenv("AMPLIFY_CHROMIUM", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BrowserUnavailable, match="apt-get install chromium"):
        find_browser()
    with pytest.raises(BrowserUnavailable, match="/nowhere/chromium"):
        find_browser("/nowhere/chromium")


def _check_script():
    spec = importlib.util.spec_from_file_location("check_report", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_check_script_exits_2_without_browser(media, tmp_path, capsys):
    out = write_report(tmp_path / "out", "Main job", _sections(media))
    assert _check_script().main([out["html"], "--chromium", str(tmp_path / "no-browser")]) == 2
    assert "apt-get install chromium" in capsys.readouterr().out


def test_every_figure_loads_in_a_real_browser(media, tmp_path, capsys):
    try:
        find_browser()
    except BrowserUnavailable as err:
        skip_or_fail_under_ci(f"no headless browser for the report check: {err}")
    out = write_report(tmp_path / "out", "Main job", _sections(media, videos=True))
    result = check_report_in_browser(out["html"])
    assert (result["images"], result["images_ok"], result["videos"], result["videos_ok"]) == (2, 2, 1, 1), result
    assert result["failures"] == [] and result["browser"]
    assert _check_script().main([out["html"]]) == 0

    # The check can fail: an undecodable image and video inserted into a copy of the page.
    broken = tmp_path / "broken" / "report.html"
    broken.parent.mkdir()
    shutil.copy(out["html"], broken)
    broken.write_text(broken.read_text().replace("<main>", "<main>" + BROKEN_MEDIA, 1))
    result = check_report_in_browser(broken)
    assert (result["images"], result["images_ok"], result["videos"], result["videos_ok"]) == (3, 2, 2, 1), result
    assert len(result["failures"]) == 2
    assert result["failures"][0].startswith("image data:image/png;base64,")
    assert result["failures"][1].startswith("video data:video/webm;base64,")
    capsys.readouterr()
    assert _check_script().main([str(broken)]) == 1
    assert '"images_ok": 2' in capsys.readouterr().out
