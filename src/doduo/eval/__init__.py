"""Evaluation: the TAP-Vid metric and protocol, offline benchmarks with real ground truth.

* :mod:`doduo.eval.metrics` — ``compute_tapvid_metrics`` (official semantics) and average distance.
* :mod:`doduo.eval.tapvid` — TAP-Vid pickle readers, 256x256 convention, query sampling.
* the tracking algorithm it scores (direct query-frame matching, honest occlusion) is the application's:
  :mod:`doduo.track.protocol`.
* :mod:`doduo.eval.tapvid_protocol` — the paper's TAP-Vid protocol on one video: which frames are scored, oracle/honest scores.
* :mod:`doduo.eval.runner` — whole-dataset evaluation, resumable, in shards.
* ``torchrun ... -m doduo eval tapvid`` — shards over processes and machines (:mod:`doduo.distributed`), merged on rank 0.
* :mod:`doduo.eval.benchmarks` — Middlebury stereo, ViSP Castle-simu, photo stress set.
"""
from .metrics import average_distance, compute_tapvid_metrics

__all__ = ["compute_tapvid_metrics", "average_distance"]
