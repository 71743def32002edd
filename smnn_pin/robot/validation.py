"""Checks that a model is one smnn_pin can simulate: its URDF, its joints and its inertias.

:func:`check_urdf` reads the file (well formed XML, a valid URDF by yourdfpy);
:func:`check_model` accepts fixed-base chains of revolute, prismatic and continuous joints;
:func:`check_simulable` adds what the dynamics need: physical link inertias
(:func:`inertia_defect`), no mimic joint among the controlled ones, and a non-singular M(q).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
import pinocchio as pin

from ..exceptions import UnsupportedModelError, URDFError

# (unbounded revolute) joints: nq = 2 (cos, sin), nv = 1.
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_CONTINUOUS = {
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
}
_SUPPORTED = _REVOLUTE | _PRISMATIC | _CONTINUOUS


def check_model(model: pin.Model, name: str) -> None:
    """Refuse a model with no joint, a floating base, or a joint neither revolute, prismatic nor continuous.

    Raises:
        UnsupportedModelError: Names the joint and its kind.
    """
    if model.nv == 0:
        raise UnsupportedModelError(f"Robot {name} has no actuated joint (nv = 0): nothing to control")
    for i in range(1, model.njoints):
        kind = model.joints[i].shortname()
        if kind == "JointModelFreeFlyer":
            raise UnsupportedModelError(
                f"Robot {name} has a floating base (joint '{model.names[i]}' is a free flyer); "
                "smnn_pin controls fixed-base chains only. Supported joint kinds: "
                "revolute, prismatic, continuous"
            )
        if kind not in _SUPPORTED:
            raise UnsupportedModelError(
                f"Robot {name}: joint '{model.names[i]}' is a {kind}; supported joint kinds are "
                "revolute, prismatic and continuous"
            )


def _links_without_inertia(urdf_path: Path | None) -> dict[str, str]:
    """URDF link name -> what its inertial data lacks (no ``<inertial>``, or zero mass and inertia)."""
    facts = _urdf_facts(urdf_path)
    out = {link: "no <inertial>" for link in facts.no_inertial}
    for link, (mass, inertia) in facts.inertials.items():
        if mass <= 0 and not np.any(np.diag(inertia)):
            out[link] = "mass 0 and no inertia"
    return out


def _check_inertia(model: pin.Model, name: str, q: np.ndarray, urdf_path: Path | None) -> None:
    """Refuse a model whose M(q) is singular because moving links carry no inertial data.

    A joint whose whole subtree (the links it moves) has zero mass and zero
    rotational inertia gives M(q) a zero column, whatever q. Links merged into a
    locked joint's parent (e.g. locked fingers) count with that parent.

    Raises:
        UnsupportedModelError: Names the joints, the links they move and what the links lack.
    """

    def empty(j: int) -> bool:
        inertia = model.inertias[j]
        return bool(inertia.mass <= 0 and not np.any(np.abs(np.asarray(inertia.inertia)) > 0))

    joints = [j for j in range(1, model.njoints) if all(empty(k) for k in model.subtrees[j])]
    if not joints:
        data = model.createData()
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        if not np.all(np.isfinite(M)):
            rows = sorted({int(i) for i in np.flatnonzero(~np.all(np.isfinite(M), axis=1))})
            bad = [model.names[j] for j in range(1, model.njoints) if model.joints[j].idx_v in rows]
            raise UnsupportedModelError(
                f"Robot {name}: M(q) at the home posture is not finite in the rows of joint(s) {bad}; "
                "check the URDF's origins, axes and inertials for inf or nan"
            )
        diag = np.diag(M)
        zero = [
            j
            for j in range(1, model.njoints)
            if diag[model.joints[j].idx_v] <= 1e-12 * max(diag.max(), 1e-300)
        ]
        if not zero:
            return
        raise UnsupportedModelError(
            f"Robot {name}: M(q) is singular: joint(s) {[model.names[j] for j in zero]} move links with no "
            "inertia about their axis; give those links an <inertial> with mass > 0 and a non-zero inertia"
        )
    lacking = _links_without_inertia(urdf_path)
    moved = sorted({k for j in joints for k in model.subtrees[j]})
    links = [
        f.name
        for f in model.frames
        if f.type == pin.FrameType.BODY and f.parentJoint in moved and (not lacking or f.name in lacking)
    ]
    what = ", ".join(f"{link} ({lacking.get(link, 'mass 0 and no inertia')})" for link in links)
    raise UnsupportedModelError(
        f"Robot {name}: links without inertial data: {what}; joint(s) "
        f"{[model.names[j] for j in joints]} move only massless links, so M(q) is singular. "
        "Give each moving link an <inertial> with mass > 0 and a non-zero inertia, "
        "or lock those joints (--lock NAME, locked_joints=...)"
    )


#: Inertia rounding allowance: a violation of positive semi-definiteness or of the triangle
#: inequality up to this fraction of the largest principal moment is accepted. Physical reason:
#: URDFs print the six entries with a few significant digits; 3 digits move each entry, hence
#: each principal moment, by up to 0.5 % of the largest one, and an exact thin rod or flat plate
#: (I1 + I2 = I3, or a zero moment) must still load. The defects found in real URDFs are 9 % and more.
INERTIA_ROUNDING = 1e-2


@dataclass(frozen=True)
class _UrdfFacts:
    """What the dynamics checks read from a URDF's text: link inertials and mimic tags."""

    inertials: dict[str, tuple[float, np.ndarray]]  # link -> (mass, 3x3 rotational inertia)
    unreadable: dict[str, str]  # link -> what could not be read
    mimic: dict[str, str]  # mimic joint -> the joint it mimics
    no_inertial: list[str]  # links without <inertial>, in the file's order
    frames: dict[str, np.ndarray]  # link -> rotation of its <inertial><origin rpy> in the link frame


def _urdf_facts(urdf_path: Path | None) -> _UrdfFacts:
    facts = _UrdfFacts({}, {}, {}, [], {})
    if urdf_path is None or not Path(urdf_path).is_file():
        return facts
    try:
        root = ET.parse(urdf_path).getroot()
    except ET.ParseError:
        return facts
    for link in root.iter("link"):
        name, inertial = link.get("name", ""), link.find("inertial")
        if inertial is None:
            facts.no_inertial.append(name)
            continue
        mass, inertia = inertial.find("mass"), inertial.find("inertia")
        origin = inertial.find("origin")
        try:
            m = float(mass.get("value", "0")) if mass is not None else 0.0
            e = {k: float(inertia.get(k, "0")) if inertia is not None else 0.0 for k in _INERTIA_KEYS}
            rpy = [float(x) for x in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            facts.frames[name] = np.asarray(pin.rpy.rpyToMatrix(*rpy), dtype=float)
        except (ValueError, TypeError) as err:
            facts.unreadable[name] = f"unreadable inertial ({err})"
            continue
        J = np.array(
            [
                [e["ixx"], e["ixy"], e["ixz"]],
                [e["ixy"], e["iyy"], e["iyz"]],
                [e["ixz"], e["iyz"], e["izz"]],
            ]
        )
        facts.inertials[name] = (m, J)
    for joint in root.iter("joint"):
        mimic = joint.find("mimic")
        if mimic is not None:
            facts.mimic[joint.get("name", "")] = mimic.get("joint", "?")
    return facts


_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")


def link_inertials(urdf_path: Path | None) -> dict[str, tuple[float, np.ndarray, np.ndarray]]:
    """Each URDF link with a readable ``<inertial>`` -> (mass, inertia, frame), in the file's order.

    The rotational inertia (3, 3) is in the link's inertial frame; the frame is that frame's rotation
    (3, 3) in the link's frame (``<inertial><origin rpy>``).
    """
    facts = _urdf_facts(urdf_path)
    return {link: (m, J, facts.frames[link]) for link, (m, J) in facts.inertials.items()}


#: What the refusal of a triangle inequality's violation adds: the option that balances it.
BALANCE_HINT = (
    "balance such links with --balance-inertia (balance_inertia=True: the smallest change of their "
    "principal moments that satisfies the triangle inequality, listed in the record)"
)


def inertia_defect(mass: float, inertia: np.ndarray) -> str | None:
    """What makes a link's mass and rotational inertia non-physical, or None.

    Negative or non-finite mass; non-finite entries; a negative principal moment (not positive
    semi-definite) or principal moments that violate the triangle inequality I1 + I2 >= I3,
    both beyond :data:`INERTIA_ROUNDING` of the largest moment.
    """
    if not np.isfinite(mass):
        return f"mass {mass} is not finite"
    if mass < 0:
        return f"negative mass {mass:g} kg"
    if not np.all(np.isfinite(inertia)):
        return "inertia entries not finite"
    moments = np.linalg.eigvalsh(inertia)
    allowance = INERTIA_ROUNDING * max(abs(moments).max(), 0.0)
    shown = ", ".join(f"{x:.3g}" for x in moments)
    if moments[0] < -allowance:
        return f"inertia not positive semi-definite (principal moments {shown} kg m^2)"
    if moments[0] + moments[1] < moments[2] - allowance:
        return f"principal moments {shown} kg m^2 violate the triangle inequality I1 + I2 >= I3"
    return None


def moved_links(model: pin.Model) -> set[str]:
    """Names of the links whose body frame a joint of ``model`` moves (not fixed to the world)."""
    return {f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint > 0}


def _check_links_and_mimic(
    model: pin.Model, name: str, urdf_path: Path | None, balanced: Mapping[str, np.ndarray] | None = None
) -> None:
    """Refuse non-physical inertials on moving links, and mimic joints among the controlled ones.

    Links fixed to the world (after locking) do not enter the dynamics and are not checked. A link in
    ``balanced`` is checked with that rotational inertia (in its inertial frame) instead of the URDF's.
    Pinocchio parses ``<mimic>`` (``mimic=True``) but its forward dynamics (ABA) does not
    support mimic joints: a mimic joint must be locked (then it no longer follows its primary).

    Raises:
        UnsupportedModelError: One line naming every link and joint at fault, and why.
    """
    facts = _urdf_facts(urdf_path)
    moved = moved_links(model)
    problems = [f"link {link}: {why}" for link, why in facts.unreadable.items() if link in moved]
    triangle = False
    for link, (mass, inertia) in facts.inertials.items():
        why = inertia_defect(mass, (balanced or {}).get(link, inertia)) if link in moved else None
        if why:
            problems.append(f"link {link}: {why}")
            triangle = triangle or "triangle inequality" in why
    controlled = {model.names[i] for i in range(1, model.njoints)}
    mimics = [(j, p) for j, p in facts.mimic.items() if j in controlled]
    if mimics:
        listed = ", ".join(f"{j} (mimics {p})" for j, p in mimics)
        problems.append(
            f"URDF mimic joints {listed}: Pinocchio's forward dynamics (ABA) does not simulate mimic "
            "joints; lock them (--lock NAME, with the joint they mimic if it must not move alone) or "
            "control a chain without them (--tip LINK)"
        )
    if triangle:
        problems.append(BALANCE_HINT)
    if problems:
        raise UnsupportedModelError(f"Robot {name} cannot be simulated: {'; '.join(problems)}")


def check_urdf(path: Path) -> None:
    """Check that a URDF file exists and is well formed and valid (yourdfpy).

    Raises:
        URDFError: Missing file, unparsable XML, or invalid URDF (errors listed).
    """
    # yourdfpy brings trimesh (0.7 s at import): loaded only when a URDF file is checked, so that
    # `import smnn_pin` stays light.
    import yourdfpy

    if not path.is_file():
        raise URDFError(str(path), "file does not exist")
    # yourdfpy silently recovers from broken XML, so parse strictly first.
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise URDFError(str(path), f"malformed XML: {err}") from err
    if root.tag != "robot":
        raise URDFError(str(path), f"the root element is <{root.tag}>, a URDF's is <robot>")
    try:
        urdf = yourdfpy.URDF.load(
            str(path), build_scene_graph=False, load_meshes=False, load_collision_meshes=False
        )
    except Exception as err:  # yourdfpy raises lxml and its own errors
        raise URDFError(str(path), f"cannot be parsed: {err}") from err
    if not urdf.validate():
        errors = "; ".join(str(e) for e in urdf._errors)
        raise URDFError(str(path), f"invalid URDF: {errors}")


def check_simulable(
    model: pin.Model,
    name: str,
    q_home: np.ndarray,
    urdf_path: Path | None,
    balanced: Mapping[str, np.ndarray] | None = None,
) -> None:
    """Refuse a (reduced) model the dynamics cannot run: its joints, link inertias, mimics, M(q).

    Args:
        model: The model after locking joints.
        name: The robot's name, for the messages.
        q_home: A configuration of ``model`` (nq,) at which M(q) is checked.
        urdf_path: The URDF the model was built from (its inertials and mimic tags), or None.
        balanced: Links whose rotational inertia was balanced (:mod:`.balance`) -> that inertia.

    Raises:
        UnsupportedModelError: Floating base, unsupported joint, no joint, non-physical inertials
            on moving links, mimic joints among the controlled ones, or a singular M(q).
    """
    check_model(model, name)
    _check_links_and_mimic(model, name, urdf_path, balanced)
    _check_inertia(model, name, q_home, urdf_path)
