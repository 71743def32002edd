"""The paper's studies: :class:`Study` (a controller, a reference, a case, seeds) and :func:`paper_studies`.

The list is the table of :mod:`smnn_pin.studies.paper`: Figs 4-11 and the two CT
triangle runs of the comparison table, on the paper's two-link arm.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ...exceptions import ConfigurationError
from ...scenario import PAPER_ROBOT, Scenario


@dataclass(frozen=True)
class Study:
    """One study of the paper: a controller on a reference in a case, over seeds.

    Attributes:
        name: Folder name, e.g. ``fig6_smnn_sinusoid_case1``.
        controller: Controller registry name.
        reference: ``sinusoid`` or ``triangle``.
        case: 1 (no friction) or 2 (friction).
        seeds: Seeds to run (the figure shows the first).
        figure: The paper's figure, e.g. ``Fig. 6`` (None: table only).
        controller_options: Controller options (default: the paper's gains).
    """

    name: str
    controller: str
    reference: str
    case: int
    seeds: tuple[int, ...] = (0,)
    figure: str | None = None
    controller_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ConfigurationError(f'Study "{self.name}" needs at least one seed, got {self.seeds}')

    def scenario(self, seed: int, horizon: float = 10.0, **changes: Any) -> Scenario:
        """The scenario of one seed of this study (other Scenario fields via ``changes``)."""
        return Scenario(
            robot=PAPER_ROBOT,
            controller=self.controller,
            controller_options=dict(self.controller_options),
            reference=self.reference,
            case=self.case,
            horizon=horizon,
            seed=seed,
            **changes,
        )


def paper_studies(n_seeds: int = 5, seed: int = 0) -> list[Study]:
    """The paper's studies (module table), NN alone over ``n_seeds`` seeds.

    Args:
        n_seeds: Number of seeds of the NN-alone studies (``seed``, ``seed + 1``, ...).
        seed: Seed of the single-seed studies and first seed of the NN-alone ones.

    Raises:
        ConfigurationError: ``n_seeds`` < 1.
    """
    if isinstance(n_seeds, bool) or not isinstance(n_seeds, (int, np.integer)) or n_seeds < 1:
        raise ConfigurationError(f"n_seeds must be an integer >= 1, got {n_seeds!r}")
    many = tuple(range(seed, seed + int(n_seeds)))
    one = (seed,)
    return [
        Study("fig4_ct_sinusoid_case1", "ct", "sinusoid", 1, one, "Fig. 4"),
        Study("fig5_ct_sinusoid_case2", "ct", "sinusoid", 2, one, "Fig. 5"),
        Study("fig6_smnn_sinusoid_case1", "smnn", "sinusoid", 1, one, "Fig. 6"),
        Study("fig7_smnn_sinusoid_case2", "smnn", "sinusoid", 2, one, "Fig. 7"),
        Study("fig8_nn_sinusoid_case1", "nn", "sinusoid", 1, many, "Fig. 8"),
        Study("fig9_nn_sinusoid_case2", "nn", "sinusoid", 2, many, "Fig. 9"),
        Study("fig10_smnn_triangle_case1", "smnn", "triangle", 1, one, "Fig. 10"),
        Study("fig11_smnn_triangle_case2", "smnn", "triangle", 2, one, "Fig. 11"),
        Study("ct_triangle_case1", "ct", "triangle", 1, one),
        Study("ct_triangle_case2", "ct", "triangle", 2, one),
        # the field's baselines (issue 15): extra rows, no paper figure
        Study("slotine_li_sinusoid_case1", "slotine-li", "sinusoid", 1, one),
        Study("slotine_li_sinusoid_case2", "slotine-li", "sinusoid", 2, one),
        Study("smc_sinusoid_case1", "smc", "sinusoid", 1, one),
        Study("smc_sinusoid_case2", "smc", "sinusoid", 2, one),
    ]
