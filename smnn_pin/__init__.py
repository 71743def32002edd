"""smnn_pin: tracking control of robot manipulators on Pinocchio.

The sliding-mode neural-network controller of R.-J. Wai (Neurocomputing, 2003),
its baselines, and the machinery to simulate, measure, plot and animate them on
any fixed-base URDF chain.
"""

from .exceptions import SimulationDiverged, SmnnPinError
from .robot import Payload, Robot, load_robot

__version__ = "0.1.0"

__all__ = ["Payload", "Robot", "SimulationDiverged", "SmnnPinError", "load_robot", "__version__"]
