"""Overlay videos are H.264 MP4 (PyAV): decoded back here, and played by headless Chromium when it is installed."""
from __future__ import annotations

import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest

av = pytest.importorskip("av")

from doduo.track import H264Writer, OverlayWriter  # noqa: E402

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
T, H, W, FPS = 12, 49, 65, 12.0  # odd sizes on purpose: yuv420p needs even ones


def _frames() -> list[np.ndarray]:
    y, x = np.mgrid[0:H, 0:W]
    return [np.stack([(x * 4 + 8 * k) % 256, (y * 5) % 256, np.full_like(x, 40 + 10 * k)], -1).astype(np.uint8) for k in range(T)]


def _decode(path: Path):
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        info = {"codec": s.codec_context.name, "pix_fmt": s.codec_context.pix_fmt, "size": (s.height, s.width),
                "rate": float(s.average_rate), "format": c.format.name}
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(s)]
    return info, frames


def test_h264_writer_roundtrip(tmp_path):
    path = tmp_path / "clip.mp4"
    with H264Writer(path, fps=FPS) as w:
        for f in _frames():
            w.write(f)
    info, frames = _decode(path)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p" and "mp4" in info["format"]
    assert info["size"] == (H + 1, W + 1) and info["rate"] == pytest.approx(FPS)
    assert len(frames) == T
    err = [np.abs(a[:H, :W].astype(int) - b.astype(int)).mean() for a, b in zip(frames, _frames())]
    assert max(err) < 6.0, err  # lossy, but the same pictures
    with open(path, "rb") as fh:  # +faststart: the index (moov) precedes the media data (mdat)
        head = fh.read(4096)
    assert b"moov" in head


def test_h264_writer_rejects_bad_frames(tmp_path):
    w = H264Writer(tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="uint8 RGB"):
        w.write(np.zeros((8, 8), np.uint8))
    w.write(np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="differs"):
        w.write(np.zeros((10, 8, 3), np.uint8))
    w.close()
    w.close()  # idempotent


def test_overlay_writer_mp4_is_h264(tmp_path):
    path = tmp_path / "ov.mp4"
    ov = OverlayWriter(path, FPS, num_points=2)
    pts = np.array([[10.0, 10.0], [30.0, 20.0]])
    for k, f in enumerate(_frames()):
        ov(k, f, pts + k, np.array([True, k % 2 == 0]))
    ov.close()
    info, frames = _decode(path)
    assert info["codec"] == "h264" and len(frames) == T


PAGE = """<!doctype html><html><body><video id="v" muted playsinline src="{src}"></video><script>
const v = document.getElementById('v');
v.addEventListener('error', () => {{ document.title = 'error ' + (v.error ? v.error.code : '?'); }});
const report = () => {{
  document.title = ['ok', v.readyState, v.duration.toFixed(3), v.videoWidth, v.videoHeight, v.currentTime > 0].join(' ');
}};
// Playback runs on the media clock, not on headless Chromium's virtual time: report at the first
// timeupdate past zero, and only fall back to a report (advanced false) after 4 s of virtual time.
v.addEventListener('timeupdate', () => {{ if (v.currentTime > 0) report(); }});
v.addEventListener('loadeddata', () => {{
  v.play().then(() => setTimeout(report, 4000), e => {{ document.title = 'noplay ' + e.name; }});
}});
</script></body></html>"""


def _chromium_title(page: Path) -> str:
    """Document title after the page's script ran, from headless Chromium's DOM dump."""
    profile = tempfile.mkdtemp(prefix="doduo-chromium-")
    try:
        out = subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
             "--disable-component-update", "--no-first-run", "--mute-audio", "--autoplay-policy=no-user-gesture-required",
             f"--user-data-dir={profile}", "--virtual-time-budget=8000", "--dump-dom", page.as_uri()],
            capture_output=True, text=True, timeout=120)
    finally:
        shutil.rmtree(profile, ignore_errors=True)
    start, end = out.stdout.find("<title>"), out.stdout.find("</title>")
    return out.stdout[start + 7:end] if start >= 0 else f"no title (rc {out.returncode}): {out.stderr[-500:]}"


@pytest.mark.browser
def test_overlay_plays_in_headless_chromium(tmp_path):
    if not Path(CHROMIUM).exists():
        pytest.skip(f"needs Debian chromium ({CHROMIUM})")
    path = tmp_path / "ov.mp4"
    ov = OverlayWriter(path, FPS, num_points=1)
    for k, f in enumerate(_frames() * 2):  # 24 frames, 2 s
        ov(k, f, np.array([[20.0 + k, 20.0]]), np.array([True]))
    ov.close()
    page = tmp_path / "play.html"
    page.write_text(PAGE.format(src=path.name))
    title = _chromium_title(page)
    assert title.startswith("ok"), title
    _, ready, duration, width, height, advanced = title.split()
    assert int(ready) >= 2 and float(duration) == pytest.approx(2 * T / FPS, abs=0.1)
    assert (int(width), int(height)) == (W + 1, H + 1) and advanced == "true"
