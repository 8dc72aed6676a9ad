"""What training reads pictures from: video files (OpenCV), frame folders (YouTube-VOS layout), photo folders.

A :class:`Clip` is one video: a name, a frame count, a frame rate and random access to RGB frames.
:func:`discover_clips` turns the ``data.videos`` / ``data.frame_dirs`` config entries into clips.
:class:`PhotoCollection` holds the photos that synthetic pairs are rendered from.
"""
from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Optional, Sequence

import cv2
import numpy as np

VIDEO_EXTS = (".avi", ".mp4", ".mkv", ".mov", ".webm", ".mpg", ".mpeg", ".m4v")
IMAGE_EXTS = (".jpg", ".jpeg", ".png", ".bmp", ".ppm", ".pgm", ".tif", ".tiff", ".webp")


class Clip:
    """One video's frames. Subclasses implement :meth:`read`."""

    def __init__(self, name: str, num_frames: int, fps: float) -> None:
        self.name = name
        self.num_frames = num_frames
        self.fps = fps

    def read(self, index: int) -> np.ndarray:
        """Frame ``index`` as uint8 RGB ``[H, W, 3]``."""
        raise NotImplementedError

    def frame_name(self, index: int) -> str:
        """The file stem used for this frame in a parallel mask tree (``<seg_dir>/<clip>/<stem>.png``)."""
        return f"{index:05d}"

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.name!r}, frames={self.num_frames}, fps={self.fps:g})"


class VideoClip(Clip):
    """A video file decoded with OpenCV; sequential reads are cheap, seeks reopen at the frame.

    The frame count is the number of frames that actually decode (one pass of ``grab`` at open).
    """

    def __init__(self, path: str | os.PathLike, name: Optional[str] = None) -> None:
        self.path = str(path)
        cap = cv2.VideoCapture(self.path)
        if not cap.isOpened():
            raise ValueError(f"cannot open video {self.path}; is it a video file OpenCV can decode?")
        fps = cap.get(cv2.CAP_PROP_FPS) or 25.0
        cap.release()
        count = self._count_by_decoding()  # container counts can be wrong (tree.avi: 444 said, 68 decode)
        super().__init__(name or Path(self.path).stem, count, float(fps))
        self._cap: Optional[cv2.VideoCapture] = None
        self._next = 0

    def _count_by_decoding(self) -> int:
        cap = cv2.VideoCapture(self.path)
        n = 0
        while cap.grab():
            n += 1
        cap.release()
        return n

    def read(self, index: int) -> np.ndarray:
        if not 0 <= index < self.num_frames:
            raise IndexError(f"{self.name}: frame {index} out of range [0, {self.num_frames})")
        if self._cap is None or index < self._next or index > self._next + 30:
            if self._cap is not None:
                self._cap.release()
            self._cap = cv2.VideoCapture(self.path)
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, index)
            self._next = index
        while self._next < index:  # short forward skips decode sequentially (exact, unlike seeking)
            self._cap.grab()
            self._next += 1
        ok, frame = self._cap.read()
        self._next += 1
        if not ok:
            raise RuntimeError(f"{self.name}: could not decode frame {index}")
        return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)

    def __getstate__(self) -> dict:  # picklable for DataLoader workers: drop the open capture
        state = dict(self.__dict__)
        state["_cap"], state["_next"] = None, 0
        return state


class FrameFolderClip(Clip):
    """A folder of frame images, sorted by file name."""

    def __init__(self, folder: str | os.PathLike, fps: float, name: Optional[str] = None) -> None:
        self.files = sorted(p for p in Path(folder).iterdir() if p.suffix.lower() in IMAGE_EXTS)
        if not self.files:
            raise ValueError(f"no frames ({', '.join(IMAGE_EXTS)}) in {folder}")
        super().__init__(name or Path(folder).name, len(self.files), fps)

    def read(self, index: int) -> np.ndarray:
        img = cv2.imread(str(self.files[index]), cv2.IMREAD_COLOR)
        if img is None:
            raise RuntimeError(f"cannot read frame {self.files[index]}")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def frame_name(self, index: int) -> str:
        return self.files[index].stem


def _frame_folders(root: Path) -> list[Path]:
    """Folders holding frames: ``root/JPEGImages/*``, ``root/*`` or ``root`` itself."""
    if (root / "JPEGImages").is_dir():
        root = root / "JPEGImages"
    subs = sorted(d for d in root.iterdir() if d.is_dir() and any(f.suffix.lower() in IMAGE_EXTS for f in d.iterdir()))
    if subs:
        return subs
    if any(f.suffix.lower() in IMAGE_EXTS for f in root.iterdir()):
        return [root]
    return []


def discover_clips(videos: Sequence[str] = (), frame_dirs: Sequence[str] = (), frame_rate: float = 24.0) -> list[Clip]:
    """Clips from video files / folders of videos, and from frame-folder trees.

    Args:
        videos: video files, or folders searched (non-recursively) for video files.
        frame_dirs: YouTube-VOS roots (``JPEGImages/<video>/*.jpg``), folders of frame folders, or
            a single frame folder.
        frame_rate: frame rate assumed for frame folders.

    Returns:
        Clips with at least 2 frames, names made unique.
    """
    clips: list[Clip] = []
    for entry in videos:
        p = Path(entry)
        if p.is_dir():
            files = sorted(f for f in p.iterdir() if f.suffix.lower() in VIDEO_EXTS)
        elif p.is_file():
            files = [p]
        else:
            raise FileNotFoundError(f"video {p} not found")
        clips.extend(VideoClip(f) for f in files)
    for entry in frame_dirs:
        p = Path(entry)
        if not p.is_dir():
            raise FileNotFoundError(f"frame folder {p} not found")
        clips.extend(FrameFolderClip(d, frame_rate) for d in _frame_folders(p))
    clips = [c for c in clips if c.num_frames >= 2]
    seen: dict[str, int] = {}
    for c in clips:  # unique names (they key the caches and the mask tree)
        n = seen.get(c.name, 0)
        seen[c.name] = n + 1
        if n:
            c.name = f"{c.name}_{n}"
    if not clips:
        raise ValueError("no training clips found; set data.videos or data.frame_dirs to real videos / frame folders")
    return clips


def _picture_key(path: Path) -> str:
    """Files that are one picture at several resolutions share this key (KDE ``contents/images/WxH.jpg``
    folders; ``Name_1920x1080.png`` / ``Name_Portrait`` variants)."""
    if path.parent.name.startswith("images") and path.stem[:1].isdigit():
        return str(path.parent)
    stem = re.sub(r"([_-]?\d{3,4}x\d{3,4})|([_-]?portrait)", "", path.stem, flags=re.IGNORECASE)
    return str(path.parent / stem.lower())


# colour variants of one design: GNOME's ``name-l`` / ``name-d``, KDE's ``images`` / ``images_dark``,
# MATE's ``Stripes-Dark`` / ``-Light`` and ``Ubuntu-Mate-Cold`` / ``-Warm`` / ``-Radioactive``
_VARIANT = re.compile(r"[_-](l|d|dark|light|cold|warm|radioactive)(?=$|[_-])", flags=re.IGNORECASE)


def _design_key(picture_key: str) -> str:
    """Pictures that are colour variants of one design share this key: they are held out together."""
    p = Path(picture_key)
    parts = [re.sub(r"^images_dark$", "images", part) for part in p.parts]
    return str(Path(*parts[:-1]) / _VARIANT.sub("", parts[-1]))


class PhotoCollection:
    """Unlabeled still photos (e.g. the wallpapers Debian packages ship), for synthetic motion.

    Files are found recursively; a folder holding the same picture at several resolutions (the KDE
    ``contents/images/<W>x<H>.jpg`` layout) counts once, at its largest size. Images are decoded at a
    reduced scale (libjpeg's DCT scaling) so that their shorter side stays >= ``min_side``.

    Args:
        roots: folders (searched recursively) or image files.
        min_side: smallest shorter side kept (smaller images are skipped) and the decoding target.
        exclude: path substrings never used (evaluation data must not be trained on).
    """

    def __init__(self, roots: Sequence[str], min_side: int = 320, exclude: Sequence[str] = ()) -> None:
        from PIL import Image

        files: list[Path] = []
        for entry in roots:
            p = Path(entry)
            if p.is_file():
                files.append(p)
            elif p.is_dir():
                files.extend(sorted(f for f in p.rglob("*") if f.is_file() and f.suffix.lower() in IMAGE_EXTS))
            else:
                raise FileNotFoundError(f"photo folder {p} not found; install it or remove it from data.photo_dirs")
        best: dict[str, tuple[int, Path, tuple[int, int]]] = {}
        for f in files:
            if any(x in str(f) for x in exclude):
                continue
            try:
                with Image.open(f) as im:
                    w, h = im.size
            except (OSError, ValueError):
                continue  # not an image PIL can read: skipped, never fatal for a run
            if min(h, w) < min_side:
                continue
            group = _picture_key(f)
            if group not in best or h * w > best[group][0]:
                best[group] = (h * w, f, (h, w))
        self.files = [best[g][1] for g in sorted(best)]
        self.sizes = [best[g][2] for g in sorted(best)]
        self.designs = [_design_key(g) for g in sorted(best)]
        self.min_side = min_side

    def __len__(self) -> int:
        return len(self.files)

    def read(self, index: int) -> np.ndarray:
        """Photo ``index`` as uint8 RGB ``[H, W, 3]``, its shorter side reduced towards ``min_side``."""
        h, w = self.sizes[index]
        factor = 1
        while factor < 8 and min(h, w) // (factor * 2) >= self.min_side:
            factor *= 2
        flag = {1: cv2.IMREAD_COLOR, 2: cv2.IMREAD_REDUCED_COLOR_2, 4: cv2.IMREAD_REDUCED_COLOR_4,
                8: cv2.IMREAD_REDUCED_COLOR_8}[factor]
        img = cv2.imread(str(self.files[index]), flag)
        if img is None:
            raise RuntimeError(f"cannot decode photo {self.files[index]}")
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def split(self, every: int) -> tuple[list[int], list[int]]:
        """``(train, held_out)`` indices: every ``every``-th design (sorted by path) is held out for validation.

        A design is a picture with its colour variants (light / dark, warm / cold): they are held out
        together, so no variant of a validation picture is trained on.
        """
        idx = list(range(len(self)))
        if every <= 0:
            return idx, []
        order = {d: k for k, d in enumerate(sorted(set(self.designs)))}
        is_held = [order[self.designs[i]] % every == every - 1 for i in idx]
        return [i for i in idx if not is_held[i]], [i for i in idx if is_held[i]]
