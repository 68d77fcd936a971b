"""Render a report page in headless Chromium and read back what a person would see."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

CHECK = """
<script>
window.addEventListener('load', () => {
  const imgs = [...document.images].map(i => ({src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0}));
  const tables = [...document.querySelectorAll('table')].map(t => t.querySelectorAll('tr td').length > 0 ? t.querySelectorAll('tr').length - 1 : 0);
  const vw = document.documentElement.clientWidth;
  // a table may be wider than the page only inside its own scrolling box
  const wide = [...document.querySelectorAll('table')].filter(t => {
    const box = t.closest('.scroll');
    const r = (box || t).getBoundingClientRect();
    const scrolls = box && ['auto', 'scroll'].includes(getComputedStyle(box).overflowX);
    return r.right > vw + 1 || (t.getBoundingClientRect().right > vw + 1 && !scrolls);
  }).map(t => (t.querySelector('th') || {}).textContent);
  const uncaptioned = [...document.images].filter(i => {
    const f = i.closest('figure');
    return !f || !f.querySelector('figcaption') || !f.querySelector('figcaption').textContent.trim();
  }).map(i => i.getAttribute('src'));
  const toc = [...document.querySelectorAll('nav#toc a')].map(a => ({href: a.getAttribute('href'),
    ok: !!document.getElementById(a.getAttribute('href').slice(1))}));
  const out = document.createElement('pre');
  out.id = 'motorlab-check';
  out.textContent = JSON.stringify({imgs, tables, title: document.title, viewport: vw,
    page_width: document.documentElement.scrollWidth, wide, uncaptioned, toc,
    details: document.querySelectorAll('details').length});
  document.body.appendChild(out);
});
</script>
"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--allow-file-access-from-files"]


def chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


def check_page(index: Path, profile: Path, width: int = 1280) -> dict:
    """Load a copy of ``index`` (beside it, so relative figure paths resolve) with a checking
    script appended, in a ``width``-pixel window; return {"imgs": [{src, ok}], "tables": [rows per
    table], "title", "viewport", "page_width", "wide": [tables wider than the page outside a
    scrolling box], "uncaptioned": [images without a figure caption], "toc": [{href, ok}],
    "details": number of collapsible blocks}."""
    probe = index.with_name("_browser_check.html")
    probe.write_text(index.read_text().replace("</body>", CHECK + "</body>"))
    try:
        p = subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", "--virtual-time-budget=10000",
                        f"--window-size={width},900",
                            "--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=180)
    finally:
        probe.unlink(missing_ok=True)
    m = re.search(r'<pre id="motorlab-check">(.*?)</pre>', p.stdout, re.S)
    if not m:
        raise AssertionError(f"page did not report (rc={p.returncode}): {p.stderr[-2000:]}")
    import html

    return json.loads(html.unescape(m.group(1)))


def screenshot(index: Path, out: Path, profile: Path, size: str = "1280,2400") -> Path:
    subprocess.run([chromium(), *FLAGS, f"--user-data-dir={profile}", f"--window-size={size}",
                    "--hide-scrollbars", f"--screenshot={out}", index.as_uri()],
                   capture_output=True, timeout=180, check=True)
    return out
