"""Model pools: one ``pin.ModelPool`` per distinct true model, found by :func:`model_key`.

Members whose plants have equal models (same payload) share a pool and one
batched ABA call; the controllers' nominal model has a pool of its own.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin


def model_key(model: pin.Model) -> bytes:
    """Bytes that differ when two models of the same robot have different dynamics."""
    parts = [np.asarray(model.gravity.linear, dtype=float).ravel()]
    for inertia in model.inertias:
        parts.append(np.array([inertia.mass]))
        parts.append(np.asarray(inertia.lever, dtype=float).ravel())
        parts.append(np.asarray(inertia.inertia, dtype=float).ravel())
    for placement in model.jointPlacements:
        parts.append(np.asarray(placement.homogeneous, dtype=float).ravel())
    return np.concatenate(parts).tobytes()


class _Pools:
    """One ``pin.ModelPool`` per distinct true model."""

    def __init__(self, threads: int):
        self.threads = threads
        self._pools: dict[bytes, Any] = {}

    def pool(self, key: bytes, model: pin.Model) -> Any:
        if key not in self._pools:
            self._pools[key] = pin.ModelPool(pin.Model(model), self.threads)
        return self._pools[key]
