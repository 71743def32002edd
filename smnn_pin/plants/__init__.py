"""Plants: the contract they sit behind (:class:`SampledPlant`) and the plants that implement it.

* :class:`SampledPlant` (:mod:`smnn_pin.plants.base`): reset, apply events, advance one
  sample under a held torque, state.
* :class:`~smnn_pin.plant.Plant`: the Pinocchio plant (ABA + RK4 on the true model), with
  its batch :class:`~smnn_pin.plant.PlantBatch`; ``smnn_pin.plant`` stays its home.
"""

from __future__ import annotations

from ..plant import Plant, PlantBatch
from .base import SampledPlant

__all__ = ["Plant", "PlantBatch", "SampledPlant"]
