"""Screenshot a run's report.html in headless Chromium, as a user's browser shows it.

    python bench/report_screenshot.py /tmp/r-track/report            # -> report.png beside it
    python bench/report_screenshot.py /tmp/r-q/report/report.html -o /tmp/q.png --width 1400

The argument is a report folder, its ``report.html``, or a run folder with ``report/`` in
it. Before the screenshot the page is checked: every ``<img>`` is an inlined PNG that
decodes (or a file next to the page that exists) and every local link points to an existing
file; a problem is printed and the exit code is 1. The window height is the page's height
estimated from the inlined figures' sizes (at the page's 1100 px column), so one screenshot
holds the whole page. Needs ``chromium`` (Debian's package) on PATH; no Python packages
beyond the standard library.
"""

from __future__ import annotations

import argparse
import base64
import html
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
COLUMN_PX = 1100  # body { max-width } of report.html
PAGE_MARGIN_PX = 32  # body { margin: 2em }
CHROME_PX = 700  # headings, the summary table and the run details, roughly


def find_html(path: Path) -> Path:
    """The report.html meant by ``path`` (the page, its folder, or a run folder)."""
    for candidate in (path, path / "report.html", path / "report" / "report.html"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"no report.html at {path}")


def png_size(data: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG's IHDR chunk; ValueError if not a PNG."""
    if not data.startswith(PNG_MAGIC) or data[12:16] != b"IHDR":
        raise ValueError("not a PNG")
    return struct.unpack(">II", data[16:24])


def check_page(page_path: Path) -> tuple[list[str], list[tuple[int, int]]]:
    """Problems of the page's images and links, and the size of every image it shows.

    Parameters
    ----------
    page_path : pathlib.Path
        The report.html.

    Returns
    -------
    tuple
        A list of problems (empty when the page is sound) and (width, height) per image.
    """
    page = page_path.read_text(encoding="utf-8")
    problems: list[str] = []
    sizes: list[tuple[int, int]] = []
    for k, src in enumerate(re.findall(r'<img\b[^>]*\bsrc="([^"]*)"', page)):
        src = html.unescape(src)
        if src.startswith("data:image/png;base64,"):
            try:
                sizes.append(png_size(base64.b64decode(src.split(",", 1)[1], validate=True)))
            except ValueError as exc:
                problems.append(f"<img> {k + 1}: the inlined PNG does not decode ({exc})")
        elif src.startswith("data:"):
            problems.append(f"<img> {k + 1}: an inlined image that is not a PNG")
        else:
            target = page_path.parent / src
            if not target.is_file():
                problems.append(f"<img> {k + 1}: {src} does not exist")
            else:
                try:
                    sizes.append(png_size(target.read_bytes()))
                except ValueError:
                    sizes.append((COLUMN_PX, COLUMN_PX // 2))  # an SVG or other: a guess
    for href in re.findall(r'<a\b[^>]*\bhref="([^"#]+)"', page):
        href = html.unescape(href)
        if re.match(r"^[a-z]+:", href):
            continue  # an address elsewhere, not a file of the report
        if not (page_path.parent / href).is_file():
            problems.append(f"link {href} does not exist")
    n_svg = page.count("<svg")
    sizes += [(COLUMN_PX, COLUMN_PX * 2 // 3)] * n_svg  # inline SVG figures (--format svg)
    return problems, sizes


def page_height(sizes: list[tuple[int, int]], width: int) -> int:
    """The page's height (px) at this window width, estimated from its figures."""
    column = min(COLUMN_PX, width - 2 * PAGE_MARGIN_PX)
    figures = sum(round(h * min(1.0, column / w)) + 60 for w, h in sizes if w > 0)
    return CHROME_PX + figures


def screenshot(page_path: Path, out: Path, width: int = 1400, height: int | None = None,
               chromium: str = "chromium", timeout: float = 120.0) -> Path:
    """Render the page in headless Chromium and save the screenshot as a PNG.

    Parameters
    ----------
    page_path : pathlib.Path
        The report.html.
    out : pathlib.Path
        The PNG to write.
    width : int
        The window width (px).
    height : int or None
        The window height (px); None: the page's estimated height.
    chromium : str
        The Chromium executable.
    timeout : float
        Seconds Chromium may take.

    Returns
    -------
    pathlib.Path
        ``out``, written.
    """
    if height is None:
        height = page_height(check_page(page_path)[1], width)
    out = out.resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="report-shot-") as profile:
        cmd = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
               "--no-first-run", "--disable-extensions", f"--user-data-dir={profile}",
               f"--screenshot={out}", f"--window-size={width},{height}",
               page_path.resolve().as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                              check=False)
    if proc.returncode != 0 or not out.is_file():
        raise RuntimeError(f"chromium failed ({proc.returncode}): {proc.stderr.strip()[-500:]}")
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("report", type=Path, help="report folder, report.html or run folder")
    ap.add_argument("-o", "--output", type=Path, help="PNG to write (default: beside the page)")
    ap.add_argument("--width", type=int, default=1400)
    ap.add_argument("--height", type=int, default=None, help="default: the page's height")
    ap.add_argument("--chromium", default=shutil.which("chromium") or "/usr/bin/chromium")
    args = ap.parse_args(argv)
    page = find_html(args.report)
    problems, sizes = check_page(page)
    for p in problems:
        print(f"{page}: {p}", file=sys.stderr)
    out = args.output or page.with_name("report-screenshot.png")
    shot = screenshot(page, out, args.width, args.height, args.chromium)
    print(f"{len(sizes)} figure(s), {len(problems)} problem(s); wrote {shot}")
    return 1 if problems else 0


if __name__ == "__main__":
    raise SystemExit(main())
