"""Doduo weights: the one place where weight files are read, written and loaded into a network.

* :mod:`doduo.weights.meta`: the versioned, validated metadata schema :class:`WeightsMeta`
  (format version, stride, input multiple, prior, candidate ratio, upsampler, training provenance).
* :mod:`doduo.weights.files`: :func:`read_weights` (official checkpoints, bare state dicts,
  ``.safetensors`` + sidecar ``.json``) and :func:`write_weights`.
* :mod:`doduo.weights.state`: :func:`load_into`, the key-checked ``load_state_dict`` every load
  goes through, and :func:`map_official_keys`.
* :mod:`doduo.weights.network`: :func:`network_for`, the one network builder (the network a
  metadata describes), used by ``doduo.load``, the trainer and the release step.
* :mod:`doduo.weights.sources`: where a registry name's weights come from (bundled, cache, hub,
  URL) and the cache folder.

This folder also holds the project's default weights, ``doduo_dinov2s14.safetensors`` (+ ``.json``),
which the ``doduo`` model of :mod:`doduo.registry` loads.

>>> from doduo.weights import read_weights
>>> sd, meta = read_weights("model.safetensors")
>>> meta.prior, meta.candidate_ratio, meta.trained_steps_total
"""
from .files import read_weights, write_weights
from .meta import FORMAT, READ_FORMATS, WeightsError, WeightsMeta, infer_prior
from .sources import BundledFile, CacheFile, HubSource, MissingWeightsError, NoWeights, UrlSource, cache_dir
from .state import KNOWN_ROOTS, PRIOR_PREFIX, load_into, map_official_keys, trainable_state

__all__ = ["FORMAT", "READ_FORMATS", "WeightsError", "WeightsMeta", "infer_prior", "read_weights", "write_weights",
           "BundledFile", "CacheFile", "HubSource", "MissingWeightsError", "NoWeights", "UrlSource", "cache_dir",
           "KNOWN_ROOTS", "PRIOR_PREFIX", "load_into", "map_official_keys", "trainable_state"]
