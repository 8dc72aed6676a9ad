"""Frames handed to a model that reads ahead, kept until their result comes back.

The frames paths (``predict_frames_bidirectional``, ``match_frames*``) may read several frames before
yielding the first result (Doduo runs them in batches), but yield results in order: a caller that
needs each result's frame (to judge it, refine it or draw it) takes it back from here.
"""
from __future__ import annotations

from collections import deque
from typing import Callable, Generic, Iterable, Iterator, TypeVar

T = TypeVar("T")


class Remembered(Generic[T]):
    """Iterate ``frames`` (each passed through ``convert``), remembering those handed out.

    Example::

        frames = Remembered(video, to_tensor)
        for result in model_path(frames):      # may read ahead
            frame = frames.pop()               # the frame this result belongs to
    """

    def __init__(self, frames: Iterable, convert: Callable[[object], T] = lambda f: f):
        self._frames = frames
        self._convert = convert
        self._pending: deque[T] = deque()

    def __iter__(self) -> Iterator[T]:
        for f in self._frames:
            self._pending.append(self._convert(f))
            yield self._pending[-1]

    def pop(self) -> T:
        """The oldest frame handed out and not popped yet (the one the next result belongs to)."""
        if not self._pending:
            raise RuntimeError("no frame is waiting for its result: pop() once per result, after it is yielded")
        return self._pending.popleft()
