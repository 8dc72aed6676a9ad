"""Baselines that share the :class:`doduo.interface.CorrespondenceModel` interface."""
