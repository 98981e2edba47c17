"""One self-contained HTML report (and its Markdown twin) of a run, and a real-browser check of it.

``write_report(out_dir, title, sections)`` writes

- ``out_dir/report.html``: a single file that makes no request of its own (a Content-Security-Policy
  allows ``data:`` only): every figure is embedded as a base64 data URI, the CSS and the load-check
  script are inline. It opens with a table of contents and ends with a "Versions" section
  (``environment_versions()``).
- ``out_dir/report.md``: the same text and tables, its figures copied into ``out_dir/report_files/``
  and linked relatively, so the folder can be read on a code host or moved as a whole.

``check_report_in_browser(report.html)`` opens the report in headless Chromium and reads back what
the page itself measured after ``load`` (the inline script fills ``<pre id="load-check">``): every
``<img>`` decoded (``complete && naturalWidth > 0``), every ``<video>`` with a frame
(``readyState >= 2``) and no error. ``scripts/check_report.py`` is the command-line form.

Which videos play (measured with Debian bookworm's Chromium 156.0.8078.149, headless, in the
check's own flags):

- WebM, VP8 or VP9 (OpenCV ``VideoWriter`` fourcc ``VP80`` / ``VP90``): plays.
- MP4, H.264 (``avc1``): plays (a clip recorded by Chromium's own MediaRecorder decoded, and
  ``canPlayType('video/mp4; codecs="avc1.42E01E"')`` is "probably"). OpenCV's pip wheel cannot
  *write* H.264, though (fourcc ``avc1`` / ``H264`` fail to open).
- MP4, MPEG-4 Part 2 (``mp4v``, what ``tracks.viz.write_video`` and OpenCV write for ``.mp4``):
  does **not** play (the ``<source>`` errors, ``readyState`` stays 0); nor does it in Firefox or
  Safari. ``write_report`` warns when it embeds one; write GIF or WebM (``write_video(..., 'x.webm')``,
  VP8) for a report instead.
- GIF: an image, always decoded.
"""

from __future__ import annotations

import base64
import datetime
import html
import importlib.metadata
import json
import logging
import numbers
import os
import platform
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from amplify_wm.config import atomic_path, atomic_write_text

logger = logging.getLogger(__name__)

IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".gif": "image/gif"}
VIDEO_TYPES = {".mp4": "video/mp4", ".webm": "video/webm"}
FILES_DIR = "report_files"  # the Markdown twin's copies of the figures, next to report.md
MISSING = "–"  # a table cell holding None
LOAD_CHECK_TIMEOUT_MS = 10_000  # how long the page waits for a video to settle (virtual time in the check)
BROWSER_NAMES = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
VERSION_PACKAGES = ("torch", "diffusers", "transformers", "accelerate", "numpy", "mujoco", "metaworld", "einops")


# ------------------------------------------------------------------------------------------------
# Content


@dataclass
class Figure:
    """An image or a video file shown in a section.

    path: a .png / .jpg / .jpeg / .gif image or a .mp4 / .webm video. Checked to exist when the
        report is written (the error then names the section).
    caption: a line of plain text under the figure.
    """

    path: str | os.PathLike
    caption: str = ""

    def __post_init__(self) -> None:
        self.path = Path(self.path)
        suffix = self.path.suffix.lower()
        if suffix not in IMAGE_TYPES and suffix not in VIDEO_TYPES:
            raise ValueError(
                f"Figure {self.path}: unsupported suffix {self.path.suffix!r}; "
                f"use an image ({', '.join(IMAGE_TYPES)}) or a video ({', '.join(VIDEO_TYPES)})"
            )
        if not isinstance(self.caption, str):
            raise TypeError(f"Figure {self.path}: caption must be a str, got {type(self.caption).__name__}")

    @property
    def mime(self) -> str:
        suffix = self.path.suffix.lower()
        return IMAGE_TYPES.get(suffix) or VIDEO_TYPES[suffix]

    @property
    def is_video(self) -> bool:
        return self.path.suffix.lower() in VIDEO_TYPES


@dataclass
class Table:
    """A table with a header row.

    columns: the header, one name per column (at least one).
    rows: each a list of exactly ``len(columns)`` cells. Cells are shown as text: floats with 4
        significant digits, None as "–", anything else through ``str``.
    caption: a line of plain text above the table.
    """

    columns: list[str]
    rows: list[list[Any]]
    caption: str = ""

    def __post_init__(self) -> None:
        if isinstance(self.columns, str) or not self.columns:
            raise ValueError(f"Table columns must be a non-empty list of names, got {self.columns!r}")
        self.columns = [str(c) for c in self.columns]
        self.rows = [list(row) for row in self.rows]
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise ValueError(
                    f"Table {self.caption or self.columns}: row {i} has {len(row)} cells, expected "
                    f"{len(self.columns)} (columns {self.columns}): {row!r}"
                )

    def cells(self) -> list[list[str]]:
        """The rows as display text."""
        return [[format_cell(v) for v in row] for row in self.rows]


@dataclass
class Section:
    """One titled part of the report, rendered in this order: text, tables, figures, code.

    title: the heading (also the entry in the table of contents).
    text: paragraphs of plain text; `backticks` mark inline code.
    tables: shown with a header row and their caption.
    figures: images and videos, each with its caption.
    code: name -> text (e.g. a resolved YAML config), each shown collapsed.
    """

    title: str
    text: list[str] = field(default_factory=list)
    tables: list[Table] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    code: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.title, str) or not self.title.strip():
            raise ValueError(f"Section title must be a non-empty str, got {self.title!r}")
        # A bare str would be iterated as one paragraph per character.
        _check_list(self.text, str, f"Section {self.title!r}: text")
        _check_list(self.tables, Table, f"Section {self.title!r}: tables")
        _check_list(self.figures, Figure, f"Section {self.title!r}: figures")
        if not isinstance(self.code, dict) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in self.code.items()
        ):
            raise TypeError(f"Section {self.title!r}: code must be a dict of name (str) -> text (str)")


def _check_list(items: Any, kind: type, what: str) -> None:
    if not isinstance(items, list):
        raise TypeError(f"{what} must be a list of {kind.__name__}, got {type(items).__name__}")
    for i, item in enumerate(items):
        if not isinstance(item, kind):
            raise TypeError(f"{what}[{i}] must be a {kind.__name__}, got {type(item).__name__}: {item!r}")


def format_cell(value: Any) -> str:
    """Table cell text: None -> "–", bools and integers as they are, other reals with 4 significant
    digits (numpy scalars included)."""
    if value is None:
        return MISSING
    if isinstance(value, numbers.Integral):  # bool and numpy integers too
        return str(value)
    if isinstance(value, numbers.Real):
        return f"{float(value):.4g}"
    return str(value)


# ------------------------------------------------------------------------------------------------
# Versions


def environment_versions() -> dict[str, str | bool | None]:
    """Python, platform and the versions of the packages a run depends on (None: not installed),
    plus the git commit of the amplify_wm source tree (None when it is not a git checkout) and
    whether that tree had uncommitted changes to tracked files."""
    versions: dict[str, str | bool | None] = {"python": platform.python_version(), "platform": platform.platform()}
    for name in (*VERSION_PACKAGES, "amplify-wm"):
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    versions["git_commit"], versions["git_dirty"] = _git_state(Path(__file__).resolve().parent.parent)
    return versions


def _git_state(source_root: Path) -> tuple[str | None, bool | None]:
    """(HEAD, dirty) of the git checkout whose top level is ``source_root``; (None, None) when there
    is none. Only that top level counts: a package installed into a venv inside some other checkout
    must not report that checkout's commit."""

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", "-C", str(source_root), *args], capture_output=True, text=True, check=True, timeout=10
        ).stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() != source_root:
            return None, None
        return git("rev-parse", "HEAD"), bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None, None


def versions_section() -> Section:
    rows = [[name, value] for name, value in environment_versions().items()]
    table = Table(["package", "version"], rows, caption="the environment that wrote this report")
    return Section("Versions", tables=[table])


# ------------------------------------------------------------------------------------------------
# Writing


def write_report(
    out_dir: str | os.PathLike, title: str, sections: list[Section], intro: list[str] | None = None
) -> dict[str, Any]:
    """Write ``out_dir/report.html`` (self-contained) and ``out_dir/report.md`` (figures copied into
    ``out_dir/report_files/``), each atomically. A "Versions" section is appended.

    Every figure file is read before anything is written: a missing one raises FileNotFoundError
    naming the file and its section, and leaves the folder as it was.

    Returns {"html": path, "markdown": path, "figures": number of figures, "bytes": size of the HTML}.
    """
    # 1. Check the inputs and read every figure.
    intro = list(intro or [])
    _check_list(intro, str, "intro")
    _check_list(sections, Section, "sections")
    sections = [*sections, versions_section()]
    figure_bytes: dict[int, bytes] = {}  # id(figure) -> its file's bytes
    for section in sections:
        for figure in section.figures:
            if not figure.path.is_file():
                raise FileNotFoundError(f"section {section.title!r}: figure file {figure.path} does not exist")
            figure_bytes[id(figure)] = figure.path.read_bytes()
            if figure.path.suffix.lower() == ".mp4" and _mp4_video_codec(figure_bytes[id(figure)]) == "mp4v":
                logger.warning(
                    "section %r: %s is MPEG-4 Part 2 (mp4v), which browsers do not play; "
                    "write a .gif or a VP8 .webm for the report",
                    section.title,
                    figure.path,
                )

    # 2. Name the Markdown copies of the figures (unique: numbered in order of appearance).
    out_dir = Path(out_dir)
    copies: dict[int, str] = {}  # id(figure) -> name under FILES_DIR
    for figure in (f for s in sections for f in s.figures):
        if id(figure) in copies:  # the same Figure shown twice: one copy
            continue
        stem = re.sub(r"[^A-Za-z0-9._-]+", "_", figure.path.stem)
        copies[id(figure)] = f"{len(copies) + 1:02d}_{stem}{figure.path.suffix.lower()}"

    # 3. Render both documents in memory.
    written = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    page = _render_html(title, intro, sections, figure_bytes, written)
    markdown = _render_markdown(title, intro, sections, copies, written)

    # 4. Write: the figure copies first, so report.md never links a file that is not there yet.
    files_dir = out_dir / FILES_DIR
    if copies:
        files_dir.mkdir(parents=True, exist_ok=True)
        for key, name in copies.items():
            with atomic_path(files_dir / name) as tmp:
                tmp.write_bytes(figure_bytes[key])
    if files_dir.is_dir():  # copies of an earlier report that this one no longer links
        for stale in set(p.name for p in files_dir.iterdir() if p.is_file()) - set(copies.values()):
            (files_dir / stale).unlink()
    html_path, md_path = out_dir / "report.html", out_dir / "report.md"
    atomic_write_text(md_path, markdown)
    atomic_write_text(html_path, page)
    size = html_path.stat().st_size
    logger.info("wrote %s (%d figures, %.1f MB) and %s", html_path, len(copies), size / 1e6, md_path)
    return {"html": str(html_path), "markdown": str(md_path), "figures": len(copies), "bytes": size}


def _mp4_video_codec(data: bytes) -> str | None:
    """The four-character code of the first sample description of an MP4 (e.g. "avc1", "mp4v"),
    None when no ``stsd`` box is found. stsd box: type(4) version+flags(4) entry_count(4), then the
    first entry: size(4) format(4)."""
    at = data.find(b"stsd")
    if at < 0 or len(data) < at + 20:
        return None
    return data[at + 16 : at + 20].decode("latin-1")


def _anchor(index: int) -> str:
    return f"section-{index + 1}"


def _paragraph_html(text: str) -> str:
    """Escape plain text; `backticks` become <code>."""
    parts = html.escape(text).split("`")
    if len(parts) % 2 == 0:  # an unmatched backtick stays a backtick
        parts[-2:] = ["`".join(parts[-2:])]
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def _table_html(table: Table) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in table.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in table.cells())
    caption = f"<caption>{html.escape(table.caption)}</caption>" if table.caption else ""
    return f"<table>{caption}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _figure_html(figure: Figure, data: bytes) -> str:
    uri = f"data:{figure.mime};base64,{base64.b64encode(data).decode('ascii')}"
    name = html.escape(figure.path.name)
    if figure.is_video:
        media = (
            f'<video controls muted loop autoplay playsinline data-name="{name}">'
            f'<source src="{uri}" type="{figure.mime}"></video>'
        )
    else:
        media = f'<img src="{uri}" alt="{html.escape(figure.caption or figure.path.name)}" data-name="{name}">'
    caption = f"<figcaption>{html.escape(figure.caption)}</figcaption>" if figure.caption else ""
    return f"<figure>{media}{caption}</figure>"


def _code_html(name: str, text: str) -> str:
    return f"<details><summary>{html.escape(name)}</summary><pre><code>{html.escape(text)}</code></pre></details>"


def _render_html(
    title: str, intro: list[str], sections: list[Section], figure_bytes: dict[int, bytes], written: str
) -> str:
    toc = "".join(f'<li><a href="#{_anchor(i)}">{html.escape(s.title)}</a></li>' for i, s in enumerate(sections))
    body = []
    for i, section in enumerate(sections):
        parts = [f'<section id="{_anchor(i)}"><h2>{html.escape(section.title)}</h2>']
        parts += [f"<p>{_paragraph_html(t)}</p>" for t in section.text]
        parts += [_table_html(t) for t in section.tables]
        parts += [_figure_html(f, figure_bytes[id(f)]) for f in section.figures]
        parts += [_code_html(name, text) for name, text in section.code.items()]
        body.append("\n".join(parts) + "</section>")
    intro_html = "".join(f"<p>{_paragraph_html(t)}</p>" for t in intro)
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{_CSP}">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{html.escape(title)}</title>
<style>{_CSS}</style></head>
<body><main>
<h1>{html.escape(title)}</h1>
<p class="written">written {written}</p>
{intro_html}
<nav><h2>Contents</h2><ol>{toc}</ol></nav>
{chr(10).join(body)}
</main>
<pre id="load-check" hidden></pre>
<script>{_LOAD_CHECK_JS}</script>
</body></html>
"""


def _md_text(text: str) -> str:
    """Plain text for Markdown: <, > and & escaped outside `code spans` (which show them as they are)."""
    parts = text.split("`")
    return "`".join(p if i % 2 and i < len(parts) - 1 else html.escape(p, quote=False) for i, p in enumerate(parts))


def _md_cell(text: str) -> str:
    return html.escape(text, quote=False).replace("|", "\\|").replace("\n", " ")


def _md_slug(title: str) -> str:
    """The anchor a code host (GitHub) gives a heading: lower case, punctuation dropped, spaces -> '-'."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def _render_markdown(
    title: str, intro: list[str], sections: list[Section], copies: dict[int, str], written: str
) -> str:
    lines = [f"# {_md_text(title)}", "", f"written {written}", ""]
    for text in intro:
        lines += [_md_text(text), ""]
    lines += ["## Contents", ""]
    lines += [f"{i + 1}. [{_md_text(s.title)}](#{_md_slug(s.title)})" for i, s in enumerate(sections)]
    lines.append("")
    for section in sections:
        lines += [f"## {_md_text(section.title)}", ""]
        for text in section.text:
            lines += [_md_text(text), ""]
        for table in section.tables:
            if table.caption:
                lines += [f"*{_md_text(table.caption)}*", ""]
            lines.append("| " + " | ".join(_md_cell(c) for c in table.columns) + " |")
            lines.append("|" + "---|" * len(table.columns))
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in table.cells()]
            lines.append("")
        for figure in section.figures:
            link = f"{FILES_DIR}/{copies[id(figure)]}"
            label = _md_text(figure.caption or figure.path.name).replace("]", "\\]")
            # Markdown renderers show images inline but only link videos.
            lines += [f"[video: {label}]({link})" if figure.is_video else f"![{label}]({link})", ""]
            if figure.caption and not figure.is_video:
                lines += [f"*{_md_text(figure.caption)}*", ""]
        for name, text in section.code.items():
            fence = "`" * max(3, max((len(m) for m in re.findall(r"`+", text)), default=0) + 1)
            lines += [f"<details><summary>{html.escape(name)}</summary>", ""]
            lines += [fence, text.rstrip("\n"), fence, "", "</details>", ""]
    return "\n".join(lines)


# Only data: URIs and the inline style and script: the report can make no request.
_CSP = "default-src 'none'; img-src data:; media-src data:; style-src 'unsafe-inline'; script-src 'unsafe-inline'"

_CSS = """
body { font: 15px/1.5 system-ui, -apple-system, "Segoe UI", sans-serif; color: #222; margin: 0; }
main { max-width: 1100px; margin: 0 auto; padding: 1em 2em 4em; }
h1 { margin-bottom: 0.2em; } .written { color: #777; margin-top: 0; }
section { border-top: 1px solid #ddd; margin-top: 2em; }
nav ol { columns: 2; }
table { border-collapse: collapse; margin: 1em 0; font-variant-numeric: tabular-nums; }
caption { caption-side: top; text-align: left; color: #555; font-style: italic; padding-bottom: 0.3em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f3f3f3; } tbody tr:nth-child(even) { background: #fafafa; }
figure { margin: 1em 0; } figure img, figure video { max-width: 100%; border: 1px solid #ddd; }
figcaption { color: #555; font-size: 0.9em; }
code { background: #f3f3f3; padding: 0 0.2em; border-radius: 3px; }
pre { background: #f6f6f6; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
details { margin: 0.5em 0; } summary { cursor: pointer; font-family: monospace; }
"""

# Fills <pre id="load-check"> once the page has loaded and every video has a frame, has failed, or
# the timeout passed. Listeners are attached at once (the script runs after every element exists):
# a <source> that cannot be decoded fires "error" on itself, not on the <video>, and may do so
# before window "load".
_LOAD_CHECK_JS = (
    """
(function () {
  const TIMEOUT_MS = %d;
  const videos = Array.from(document.querySelectorAll('video'));
  const settled = videos.map(function (video) {
    return new Promise(function (resolve) {
      if (video.readyState >= 2 || video.error) { resolve(); return; }
      video.addEventListener('loadeddata', resolve, {once: true});
      video.addEventListener('error', resolve, {once: true});
      video.querySelectorAll('source').forEach(function (s) { s.addEventListener('error', resolve, {once: true}); });
    });
  });
  function label(el) {
    const src = el.currentSrc || el.getAttribute('src') || (el.querySelector('source') || {}).src || '';
    return el.getAttribute('data-name') || src.slice(0, 60);
  }
  function report() {
    const failures = [];
    const images = Array.from(document.querySelectorAll('img'));
    let imagesOk = 0, videosOk = 0;
    images.forEach(function (img) {
      if (img.complete && img.naturalWidth > 0) imagesOk++;
      else failures.push('image ' + label(img) + ': not decoded (naturalWidth ' + img.naturalWidth + ')');
    });
    videos.forEach(function (video) {
      if (video.readyState >= 2 && !video.error) videosOk++;
      else failures.push('video ' + label(video) + ': readyState ' + video.readyState + ', networkState '
                         + video.networkState + ', error ' + (video.error ? video.error.code : 'none'));
    });
    document.getElementById('load-check').textContent = JSON.stringify(
      {images: images.length, images_ok: imagesOk, videos: videos.length, videos_ok: videosOk, failures: failures});
  }
  window.addEventListener('load', function () {
    const timeout = new Promise(function (resolve) { setTimeout(resolve, TIMEOUT_MS); });
    Promise.race([Promise.all(settled), timeout]).then(report);
  });
})();
"""
    % LOAD_CHECK_TIMEOUT_MS
)


# ------------------------------------------------------------------------------------------------
# Browser check


class BrowserUnavailable(RuntimeError):
    """No Chromium / Chrome binary to run the report check with."""


def find_browser(chromium: str | os.PathLike | None = None) -> str:
    """The browser binary: ``chromium`` if given, else $AMPLIFY_CHROMIUM, else the first of
    chromium, chromium-browser, google-chrome, google-chrome-stable on PATH."""
    asked = chromium or os.environ.get("AMPLIFY_CHROMIUM")
    candidates = [str(asked)] if asked else list(BROWSER_NAMES)
    for name in candidates:
        found = shutil.which(name)
        if found:
            return found
    if asked:
        where = f"{asked!r} (from the argument or $AMPLIFY_CHROMIUM)"
    else:
        where = f"any of {', '.join(BROWSER_NAMES)} on PATH"
    raise BrowserUnavailable(
        f"no browser found: {where}. Install Chromium (Debian/Ubuntu: `apt-get install chromium`) or point "
        "$AMPLIFY_CHROMIUM at a Chromium or Chrome binary"
    )


def check_report_in_browser(
    html_path: str | os.PathLike, chromium: str | os.PathLike | None = None, timeout_s: float = 60
) -> dict[str, Any]:
    """Open the report in headless Chromium and return what its load-check script measured:
    {"images", "images_ok", "videos", "videos_ok", "failures": [text, ...], "browser": version}.

    Raises BrowserUnavailable when no browser is found, RuntimeError when the browser fails or the
    page's check does not finish (not a report written by ``write_report``, or it hung).
    """
    html_path = Path(html_path).resolve()
    if not html_path.is_file():
        raise FileNotFoundError(f"no report at {html_path}")
    binary = find_browser(chromium)
    version = subprocess.run([binary, "--version"], capture_output=True, text=True, timeout=timeout_s).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="amplify-report-check-") as profile:
        command = [
            binary,
            "--headless",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--no-sandbox",  # containers (and root) have no user namespaces for the sandbox; a local file only
            f"--user-data-dir={profile}",  # a fresh profile: no lock shared with a running browser
            "--no-first-run",
            "--mute-audio",
            # Virtual time runs timers (the page's own timeout) as fast as the page allows, and the DOM
            # is dumped once the budget is spent.
            f"--virtual-time-budget={LOAD_CHECK_TIMEOUT_MS + 5000}",
            "--dump-dom",
            html_path.as_uri(),
        ]
        try:
            run = subprocess.run(command, capture_output=True, text=True, timeout=timeout_s)
        except subprocess.TimeoutExpired as err:
            raise RuntimeError(f"{binary} did not finish within {timeout_s} s on {html_path}") from err
    match = re.search(r'<pre id="load-check"[^>]*>(.*?)</pre>', run.stdout, re.S)
    if run.returncode != 0 or match is None or not match.group(1).strip():
        detail = "no load check" if match is None else "the load check is empty (the page's script did not finish)"
        raise RuntimeError(
            f"{binary} on {html_path}: exit code {run.returncode}, {detail}; stderr tail:\n{run.stderr[-2000:]}"
        )
    result = json.loads(html.unescape(match.group(1)))
    return {**result, "browser": version}


__all__ = [
    "BrowserUnavailable",
    "Figure",
    "Section",
    "Table",
    "check_report_in_browser",
    "environment_versions",
    "find_browser",
    "format_cell",
    "write_report",
]
