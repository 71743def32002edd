"""Controllers: the contract and the registry of named controllers."""

from __future__ import annotations

import inspect
import re
from typing import Any, Callable

from ..exceptions import ConfigurationError
from ..robot import Robot
from .base import Controller
from .computed_torque import ComputedTorque
from .pd_gravity import PDGravity
from .practical import PRESETS, PracticalPreset, PracticalSMNN
from .rbf import RBFNetwork
from .slotine_li import SlotineLi
from .smc import SlidingMode
from .smnn import SMNN, NNOnly

#: Name -> factory(robot, **options). Other modules register theirs here.
REGISTRY: dict[str, Callable[..., Controller]] = {
    "ct": ComputedTorque,
    "pd": PDGravity,
    "smnn": SMNN,
    "nn": NNOnly,
    "smnn:custom": PracticalSMNN,  # every practical option, all off by default
    "smnn:practical": PracticalPreset,  # the ``practical`` preset (README "Practical SMNN")
    "slotine-li": SlotineLi,  # Slotine & Li 1987 adaptive, Pinocchio regressor
    "smc": SlidingMode,  # classical sliding mode on the nominal model, boundary layer
}


def make_controller(name: str, robot: Robot, **options: Any) -> Controller:
    """Build a registered controller by name.

    Raises:
        ConfigurationError: Unknown name (lists the valid ones) or bad options.
    """
    if name not in REGISTRY:
        raise ConfigurationError(f'Unknown controller "{name}"; valid controllers: {sorted(REGISTRY)}')
    try:
        return REGISTRY[name](robot, **options)
    except TypeError as err:
        unknown = re.search(r"unexpected keyword argument '(\w+)'", str(err))
        if unknown is None:
            raise ConfigurationError(f'Bad options for controller "{name}": {err}') from err
        option = unknown.group(1)
        takers = [n for n in sorted(REGISTRY) if takes_option(REGISTRY[n], option)]
        raise ConfigurationError(
            f'Bad options for controller "{name}": it takes no option "{option}" '
            f"(--{option.replace('_', '-')} on the command line); "
            + (f"the controllers that take it: {', '.join(takers)}" if takers else "no controller takes it")
        ) from err


def takes_option(factory: Callable[..., Any], option: str) -> bool:
    """Whether a registered factory takes a keyword option (following ``**options`` up the classes)."""
    chain = (
        [vars(c)["__init__"] for c in factory.__mro__ if "__init__" in vars(c)]
        if isinstance(factory, type)
        else [factory]
    )
    for fn in chain:
        try:
            params = inspect.signature(fn).parameters
        except (TypeError, ValueError):
            return False
        if option in params and params[option].kind is not inspect.Parameter.POSITIONAL_ONLY:
            return True
        if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
            return False
    return False


# Registers smnn:weighted and nn:weighted (the zoo's inertia-weighted rule).
from . import weighted as _weighted  # noqa: E402,F401

__all__ = [
    "REGISTRY",
    "SMNN",
    "ComputedTorque",
    "Controller",
    "NNOnly",
    "PDGravity",
    "PRESETS",
    "PracticalPreset",
    "PracticalSMNN",
    "RBFNetwork",
    "SlidingMode",
    "SlotineLi",
    "make_controller",
]
