"""Point tracking by direct query-frame matching: video files (``doduo track``) or in-memory videos.

>>> from doduo.track import track_video, track_points, grid_points, save_tracks
>>> res = track_video(model, "clip.mp4", query_frame=0, points=grid_points(480, 640, 8))
>>> res = track_points(model, video, queries)   # video [T, H, W, 3] / [T, 3, H, W], queries [N, 3] (t, x, y)
>>> res.tracks, res.visible                     # [T, N, 2], [T, N]
"""
from .h264 import H264Writer
from .overlay import OverlayWriter
from .tracker import (FB_THRESHOLD, DEFAULT_MAX_SIDE, PointTracks, TrackResult, output_paths, save_tracks,
                      track_points, track_video, working_side)
from ..conventions import grid_points
from .video import iter_frames, load_points, read_frame, video_info

__all__ = ["track_video", "TrackResult", "save_tracks", "OverlayWriter", "H264Writer", "grid_points", "load_points", "iter_frames",
           "read_frame", "video_info", "FB_THRESHOLD", "DEFAULT_MAX_SIDE", "track_points", "PointTracks",
           "working_side", "output_paths"]
