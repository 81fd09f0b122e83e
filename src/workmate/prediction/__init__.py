"""Trajectory prediction: the online adaptation of a network's output layer (RLS-PAA)."""

from workmate.prediction.rls import RLSAdapter, RLSConfig, RLSStats, rls_step

__all__ = ["RLSAdapter", "RLSConfig", "RLSStats", "rls_step"]
