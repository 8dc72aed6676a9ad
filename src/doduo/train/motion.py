"""Label-free motion cue for visible-region discovery: what moves in the source between the pair's frames.

The built-in segments (k-means + SLIC over frozen tokens, regions under ``min_segment_area`` dropped)
keep the large static regions (road, grass, walls) and give small moving objects no segment, so the
losses never see them. This module finds the source pixels that move *relative to the pair's global
motion*, from the two frames of the pair only (no other frames, no labels):

1. :func:`global_alignment`: a similarity (or, when it explains clearly more matches, a
   homography) source -> target from ORB matches + RANSAC, falling back to phase correlation,
   then to the identity; this absorbs the independent random crops of the two frames and, for a
   moving camera, the dominant camera motion (parallax off the dominant plane is not absorbed);
2. :func:`change_mask`: ``|source - aligned target|`` (max over channels, lightly blurred) above a
   threshold (raised adaptively on noisy pairs), inside the overlap, cleaned by a morphological
   opening / closing;
3. :func:`moving_mask`: a changed pixel is either the mover in the source or the place it moves to
   in the target (its "ghost": source background that the target's mover hides). The frame that
   holds the mover at a pixel is the one that differs more from the local *static* background,
   estimated from the unchanged source pixels around it (normalized Gaussian convolution). Only
   the source-side pixels are kept; optionally snapped to SLIC superpixels of the source;
4. :func:`motion_segments`: connected components of that mask above ``min_pixels`` -> ids.

:func:`carve_moving` removes the moving pixels from other segments, so a road segment does not also
hold the pedestrians on it; :func:`doduo.train.visible.select_segments` with ``moving=`` adds the
moving region to the top-k visible region as one extra region channel.

All inputs are uint8 ``[H, W, 3]`` RGB frames of the same size (the crops of a training pair); the
batch helper :func:`moving_masks_batch` takes the trainer's ``[B, 3, H, W]`` floats in [0, 1].
"""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np
import torch
from skimage.measure import label as connected_components
from skimage.segmentation import slic


def _gray(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image


def _plausible(m: np.ndarray) -> bool:
    """A source -> target 3x3 transform that a camera / crop change can produce (no flips, no wild warps)."""
    if not np.all(np.isfinite(m)) or abs(m[2, 2]) < 1e-8:
        return False
    m = m / m[2, 2]
    det = float(np.linalg.det(m[:2, :2]))
    return 0.5 < det < 2.0 and float(np.abs(m[2, :2]).max()) < 2e-3


def global_alignment(src: np.ndarray, dst: np.ndarray, min_inliers: int = 15, model: str = "homography",
                     homography_gain: float = 1.1) -> tuple[np.ndarray, str]:
    """Global transform ``M`` (3x3) with ``M @ [x, y, 1]`` ~ the target pixel of source pixel (x, y).

    ORB features (1000 per frame), brute-force Hamming matching with cross-check, RANSAC (2 px):
    a similarity (rotation, scale, translation: the crops of a static camera, a panning / zooming
    one), or with ``model="homography"`` a homography when it has at least ``homography_gain``
    times the similarity's inliers (planar scenes seen from a moving camera). A fit with fewer than
    ``min_inliers`` inliers or an implausible one falls back to a translation from phase
    correlation (response > 0.05), then to the identity.

    Returns:
        ``(M [3, 3] float64, method)`` with method ``"homography"``, ``"similarity"``, ``"phase"`` or ``"identity"``.
    """
    g0, g1 = _gray(src), _gray(dst)
    orb = cv2.ORB_create(nfeatures=1000, fastThreshold=10)
    k0, d0 = orb.detectAndCompute(g0, None)
    k1, d1 = orb.detectAndCompute(g1, None)
    if d0 is not None and d1 is not None and len(k0) >= min_inliers and len(k1) >= min_inliers:
        matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d0, d1)
        if len(matches) >= min_inliers:
            p0 = np.float32([k0[m.queryIdx].pt for m in matches])
            p1 = np.float32([k1[m.trainIdx].pt for m in matches])
            a, inl_a = cv2.estimateAffinePartial2D(p0, p1, method=cv2.RANSAC, ransacReprojThreshold=2.0,
                                                   maxIters=2000, confidence=0.995)
            n_sim = 0 if a is None or inl_a is None else int(inl_a.sum())
            if model == "homography":
                h, inl_h = cv2.findHomography(p0, p1, cv2.RANSAC, 2.0, maxIters=2000, confidence=0.995)
                n_hom = 0 if h is None or inl_h is None else int(inl_h.sum())
                # the 8-dof model must explain clearly more matches than the 4-dof one
                if n_hom >= max(min_inliers, int(np.ceil(homography_gain * n_sim))) and _plausible(h):
                    return h / h[2, 2], "homography"
            if n_sim >= min_inliers:
                m = np.vstack([a, [0.0, 0.0, 1.0]])
                if _plausible(m):
                    return m, "similarity"
    win = cv2.createHanningWindow(g0.shape[::-1], cv2.CV_32F)
    (dx, dy), response = cv2.phaseCorrelate(g0.astype(np.float32), g1.astype(np.float32), win)
    if response > 0.05:  # phaseCorrelate's shift maps source pixels to target pixels: g1(x + d) ~ g0(x)
        return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]]), "phase"
    return np.eye(3), "identity"


def align_target(dst: np.ndarray, transform: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """The target resampled on the source grid (``out(p) = dst(M p)``) and where it is defined.

    Args:
        transform: source -> target ``[3, 3]`` (or ``[2, 3]`` affine).

    Returns:
        ``(aligned [H, W(, C)] like dst, valid [H, W] bool)``.
    """
    h, w = shape
    m = np.vstack([transform, [0.0, 0.0, 1.0]]) if transform.shape == (2, 3) else transform
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    aligned = cv2.warpPerspective(dst, m, (w, h), flags=flags, borderMode=cv2.BORDER_REPLICATE)
    ones = np.full(dst.shape[:2], 255, np.uint8)
    valid = cv2.warpPerspective(ones, m, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    valid = cv2.erode(valid, np.ones((5, 5), np.uint8)) == 255  # drop the resampled border
    return aligned, valid


def _open_close(mask: np.ndarray, open_px: int, close_px: int) -> np.ndarray:
    m = mask.astype(np.uint8)
    if open_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_OPEN, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (open_px, open_px)))
    if close_px > 1:
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (close_px, close_px)))
    return m > 0


def _absdiff(a: np.ndarray, b: np.ndarray, blur: int, tolerance: int = 0) -> np.ndarray:
    """``min over |shift| <= tolerance`` of ``max_c |a(p) - b(p + shift)|``, Gaussian-blurred: ``[H, W]``."""
    fa, fb = a.astype(np.float32), b.astype(np.float32)
    if blur > 1:
        fa, fb = cv2.GaussianBlur(fa, (blur, blur), 0), cv2.GaussianBlur(fb, (blur, blur), 0)
    r = max(0, int(tolerance))
    pad = [(r, r), (r, r)] + ([(0, 0)] if fb.ndim == 3 else [])
    fb_pad = np.pad(fb, pad, mode="edge")
    h, w = fa.shape[:2]
    best = None
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            d = np.abs(fa - fb_pad[dy:dy + h, dx:dx + w])
            d = d.max(-1) if d.ndim == 3 else d
            best = d if best is None else np.minimum(best, d)
    return best


def change_mask(src: np.ndarray, aligned: np.ndarray, valid: np.ndarray, threshold: float = 30.0,
                blur: int = 5, tolerance: int = 0, open_px: int = 3, close_px: int = 5) -> np.ndarray:
    """Pixels where the source and the aligned target differ: ``[H, W]`` bool.

    ``tolerance``: a source pixel matches the aligned target anywhere within this many pixels
    (absorbs sub-pixel resampling and small residual misalignment at edges).

    The threshold (grey levels, 0-255) is raised to ``median + 6 * 1.4826 * MAD`` of the difference
    inside the overlap when that is larger (a global brightness change or a poor alignment should
    not flag the whole frame).
    """
    d = _absdiff(src, aligned, blur, tolerance)
    inside = d[valid]
    if inside.size:
        med = float(np.median(inside))
        mad = float(np.median(np.abs(inside - med)))
        threshold = max(threshold, med + 6.0 * 1.4826 * mad)
    return _open_close((d > threshold) & valid, open_px, close_px)


def moving_mask(src: np.ndarray, dst: np.ndarray, threshold: float = 30.0, tolerance: int = 0, sigma: float = 12.0,
                snap: bool = False, superpixel_size: int = 64, max_changed: float = 0.5, model: str = "homography",
                transform: Optional[np.ndarray] = None) -> np.ndarray:
    """Source pixels that move relative to the pair's global motion: ``[H, W]`` bool.

    Args:
        src, dst: uint8 ``[H, W, 3]`` RGB (or ``[H, W]`` grey) frames of one pair.
        threshold: change threshold in grey levels (see :func:`change_mask`).
        tolerance: residual misalignment (px) absorbed by the difference (see :func:`change_mask`).
        sigma: Gaussian scale (px) of the local static-background estimate.
        snap: keep a SLIC superpixel of the source when at least half of it is moving.
        superpixel_size: mean superpixel area for ``snap``.
        max_changed: if more than this share of the overlap changed, the alignment is not trusted
            (parallax, a cut, a lighting change) and nothing is returned.
        model: global motion model of :func:`global_alignment`.
        transform: a known source -> target transform (default: :func:`global_alignment`).
    """
    h, w = src.shape[:2]
    if transform is None:
        transform, _ = global_alignment(src, dst, model=model)
    aligned, valid = align_target(dst, transform, (h, w))
    changed = change_mask(src, aligned, valid, threshold, tolerance=tolerance)
    if not changed.any() or changed.sum() > max_changed * max(1, valid.sum()):
        return np.zeros((h, w), bool)
    static = (valid & ~cv2.dilate(changed.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)).astype(np.float32)
    s, a = src.astype(np.float32), aligned.astype(np.float32)
    if s.ndim == 2:
        s, a = s[..., None], a[..., None]
    norm = cv2.GaussianBlur(static, (0, 0), sigma) + 1e-6  # [H, W]
    bg = np.stack([cv2.GaussianBlur(s[..., c] * static, (0, 0), sigma) for c in range(s.shape[-1])], -1) / norm[..., None]
    far = norm < 1e-3  # no static pixel nearby: no background estimate, keep the change undecided (dropped)
    e_src = cv2.GaussianBlur(np.abs(s - bg).max(-1), (5, 5), 0)
    e_dst = cv2.GaussianBlur(np.abs(a - bg).max(-1), (5, 5), 0)
    moving = changed & (e_src > e_dst) & ~far
    moving = _open_close(moving, 3, 5) & valid
    if snap and moving.any():
        sp = slic(src, n_segments=max(4, h * w // superpixel_size), compactness=10.0, start_label=0,
                  channel_axis=-1 if src.ndim == 3 else None)  # [H, W]
        frac = np.bincount(sp.ravel(), weights=moving.ravel().astype(np.float64), minlength=sp.max() + 1)
        frac /= np.maximum(1, np.bincount(sp.ravel(), minlength=sp.max() + 1))
        moving = (frac[sp] >= 0.5) & valid
    return moving


def motion_segments(moving: np.ndarray, min_pixels: int = 48, max_segments: int = 16) -> np.ndarray:
    """Connected components (8-connected) of a moving mask, largest first -> int64 ids ``[H, W]`` (-1 = none)."""
    regions = connected_components(moving.astype(np.int32), background=0, connectivity=2)
    areas = np.bincount(regions.ravel())
    areas[0] = 0
    order = [r for r in np.argsort(-areas, kind="stable") if areas[r] >= min_pixels][:max_segments]
    ids = np.full(moving.shape, -1, dtype=np.int64)
    for new_id, r in enumerate(order):
        ids[regions == r] = new_id
    return ids


def moving_masks_batch(src01: torch.Tensor, dst01: torch.Tensor, min_pixels: int = 48, **kwargs) -> torch.Tensor:
    """:func:`moving_mask` for a batch of pairs, components under ``min_pixels`` dropped.

    Args:
        src01, dst01: ``[B, 3, H, W]`` floats in [0, 1] (the trainer's ``batch["src"]`` / ``["dst"]``).
        **kwargs: passed to :func:`moving_mask`.

    Returns:
        ``[B, H, W]`` float 0/1 on the inputs' device.
    """
    out = []
    for s, d in zip(src01, dst01):
        s8 = (s.permute(1, 2, 0).detach().cpu().float().numpy() * 255.0 + 0.5).clip(0, 255).astype(np.uint8)
        d8 = (d.permute(1, 2, 0).detach().cpu().float().numpy() * 255.0 + 0.5).clip(0, 255).astype(np.uint8)
        m = moving_mask(s8, d8, **kwargs)
        out.append(torch.from_numpy(motion_segments(m, min_pixels) >= 0))
    return torch.stack(out).float().to(src01.device)


def carve_moving(segs: torch.Tensor, moving: torch.Tensor) -> torch.Tensor:
    """Remove the moving pixels from one-hot segments: ``segs [B, N, H, W] * (1 - moving [B, H, W])``."""
    return segs * (1.0 - moving[:, None].to(segs.dtype))
