"""Balancing link inertias that break the triangle inequality: the robot option ``balance_inertia``.

A rigid body's principal moments of inertia about its centre of mass, I1 <= I2 <= I3, satisfy the
triangle inequality I1 + I2 >= I3 (I1 + I2 - I3 = 2 * integral of z^2 dm along the third axis).
Vendor URDFs break it (example-robot-data's allegro hands by 20 % of I3, alex_psyonic_hands by 9 %),
and the project refuses them by default, as MuJoCo and Drake do (:func:`~.validation.inertia_defect`).

With ``balance_inertia`` (CLI ``--balance-inertia``) each such link, among the links the joints move,
takes the *smallest* change that makes it valid: the nearest rotational inertia, in the Frobenius
norm, whose principal moments satisfy the inequality. With d = (I3 - I1 - I2) / 3 > 0:

    I1' = I1 + d,   I2' = I2 + d,   I3' = I1' + I2' (= I3 - d up to rounding)

on the same principal axes, so the link is exactly on the boundary I1' + I2' = I3' (a flat plate),
its mass, centre of mass, principal axes and trace (the sum of the moments) unchanged. Why it is the
nearest: the valid inertias {J : lambda_max(J) <= tr(J) / 2} are a convex set invariant under
rotations, so the nearest one shares J's eigenvectors, and the moments are the orthogonal projection
of (I1, I2, I3) onto the plane I1 + I2 - I3 = 0, which moves each by d (the other two inequalities
hold there: I1' + I3' - I2' = 2 I1' >= 0). MuJoCo's compiler option ``balanceinertia`` changes such
a body more: it sets all three moments to their mean (its ``mjCBody::Compile``).

The change is made in the nominal model (Pinocchio: the moving joint's inertia gets the change
rotated into the joint frame, ``d (E - 2 u u^T)`` with u the link's major axis), in every copy of it
(the Pinocchio plant) and, from :attr:`~smnn_pin.robot.Robot.balanced_inertia`, in the MuJoCo plant's
model of the URDF (:mod:`smnn_pin.plants.mujoco_model`). A URDF that needs no change comes out
unchanged, bit for bit. Every changed link is listed (:class:`BalancedLink`): in the run record's
``model`` (``balanced_inertia``) and once per process as an :class:`InertiaBalancedWarning`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import pinocchio as pin

from .validation import inertia_defect, link_inertials, moved_links


class InertiaBalancedWarning(UserWarning):
    """``balance_inertia`` changed link inertias (the message lists each link and by how much)."""


@dataclass(frozen=True)
class BalancedLink:
    """One link whose rotational inertia ``balance_inertia`` changed.

    Attributes:
        link: The URDF link's name.
        before: Its principal moments (I1, I2, I3) [kg m^2], ascending, as the URDF gives them.
        after: The balanced moments (I1 + d, I2 + d, I1' + I2').
        change: d = (I3 - I1 - I2) / 3 [kg m^2], by which each moment moved.
        inertia: The balanced rotational inertia (3, 3) in the link's inertial frame (its
            ``<inertial><origin>``), as the URDF's ``<inertia>`` would give it.
        frame: That frame's rotation (3, 3) in the link's frame.
        axes: The principal axes (3, 3), columns in the inertial frame, a rotation (det +1):
            ``inertia = axes diag(after) axes^T``.
    """

    link: str
    before: tuple[float, float, float]
    after: tuple[float, float, float]
    change: float
    inertia: np.ndarray
    frame: np.ndarray
    axes: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        """Plain data, for the run record."""
        return {
            "link": self.link,
            "principal_moments": list(self.before),
            "balanced_moments": list(self.after),
            "change_kg_m2": self.change,
            "change_of_largest": self.change / self.before[2],
        }

    def describe(self) -> str:
        """One phrase: the link, its moments before and after, and the change."""
        before = ", ".join(f"{x:.4g}" for x in self.before)
        after = ", ".join(f"{x:.4g}" for x in self.after)
        share = 100.0 * self.change / self.before[2]
        moved = f"each moment moved by {self.change:.3g}: {share:.2g} % of I3"
        return f"{self.link} ({before} -> {after} kg m^2, {moved})"


def balance_moments(inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """The nearest rotational inertia whose principal moments satisfy I1 + I2 >= I3 (module docstring).

    Args:
        inertia: A symmetric rotational inertia (3, 3) that violates the inequality.

    Returns:
        (balanced inertia (3, 3), moments before (3,), moments after (3,), d, principal axes (3, 3)
        as a rotation).
    """
    moments, axes = np.linalg.eigh(np.asarray(inertia, dtype=float))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    a, b, c = (float(x) for x in moments)
    d = (c - a - b) / 3.0
    after = np.array([a + d, b + d, 0.0])
    after[2] = after[0] + after[1]  # exactly on the boundary in floating point: I1' + I2' == I3'
    balanced = axes @ np.diag(after) @ axes.T
    return 0.5 * (balanced + balanced.T), moments, after, d, axes


def needs_balance(mass: float, inertia: np.ndarray) -> bool:
    """True when the link's only defect is the triangle inequality (beyond the rounding allowance)."""
    why = inertia_defect(mass, inertia)
    return why is not None and "triangle inequality" in why


def balance_links(models: Sequence[pin.Model], urdf_path: Path | None) -> list[BalancedLink]:
    """Balance, in place in every model, each moving link of the URDF that breaks the triangle inequality.

    Args:
        models: Pinocchio models of the URDF (the full model and the reduced one); a link counts as
            moving if the last model's joints move it.
        urdf_path: The URDF (the links' inertials and their frames).

    Returns:
        The links changed, in the file's order (empty: every model untouched).
    """
    if not models:
        return []
    moved = moved_links(models[-1])
    out: list[BalancedLink] = []
    for link, (mass, inertia, frame) in link_inertials(urdf_path).items():
        if link not in moved or not needs_balance(mass, inertia):
            continue
        balanced, before, after, d, axes = balance_moments(inertia)
        delta = balanced - inertia  # in the inertial frame: d (E - 2 u u^T), u the major axis
        for model in models:
            _add_rotational(model, link, frame, delta)
        out.append(
            BalancedLink(
                link,
                (float(before[0]), float(before[1]), float(before[2])),
                (float(after[0]), float(after[1]), float(after[2])),
                float(d),
                balanced,
                frame,
                axes,
            )
        )
    return out


def _add_rotational(model: pin.Model, link: str, frame: np.ndarray, delta: np.ndarray) -> None:
    """Add ``delta`` (inertial frame) to the rotational inertia of the joint body that carries ``link``.

    A change of rotational inertia alone (no mass) is the same about any point, so it adds to the
    joint body's inertia about its centre of mass, links merged into it (fixed joints) or not.
    """
    fid = next(i for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY and f.name == link)
    placement = model.frames[fid].placement
    rotation = placement.rotation @ frame  # the inertial frame in the joint frame
    joint = model.frames[fid].parentJoint
    old = model.inertias[joint]
    inertia = np.asarray(old.inertia, dtype=float) + rotation @ delta @ rotation.T
    model.inertias[joint] = pin.Inertia(float(old.mass), np.asarray(old.lever, dtype=float), inertia)


def warn_balanced(name: str, links: Sequence[BalancedLink]) -> str | None:
    """Warn once per process, in one line, that ``balance_inertia`` changed ``links``; the text or None."""
    if not links:
        return None
    text = (
        f"Robot {name}: balance_inertia changed {len(links)} link inertia(s) to satisfy the triangle "
        f"inequality I1 + I2 >= I3: " + "; ".join(b.describe() for b in links)
    )
    if text not in _WARNED:
        _WARNED.add(text)
        warnings.warn_explicit(
            text, InertiaBalancedWarning, filename="smnn_pin.robot.balance", lineno=0, module="smnn_pin.robot"
        )
    return text


#: The warnings :func:`warn_balanced` gave in this process (each once).
_WARNED: set[str] = set()
