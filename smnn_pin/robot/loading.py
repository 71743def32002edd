"""Loading a fixed-base robot: from a URDF path, a URDF shipped in robots/, or example-robot-data.

:func:`load_robot` finds the source, builds the Pinocchio model (with a sidecar JSON's gravity, armature
and end effector), locks joints (Pinocchio's reduced model), or keeps one chain of a tree
(:func:`chain_joints`), checks that the result can be simulated (:mod:`.validation`) and
returns the :class:`~smnn_pin.robot.model.Robot`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
import pinocchio as pin
from example_robot_data import robots_loader
from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

from ..exceptions import ConfigurationError, FrameNameError, JointNameError, RobotNotFoundError, URDFError
from .balance import balance_links, warn_balanced
from .model import Robot
from .validation import check_simulable, check_urdf

#: Folder of the URDFs shipped with the project: ``smnn_pin/robots`` in an installed package (the
#: wheel maps the repository's top-level ``robots/`` there), else ``robots/`` beside the package
#: (a source tree, an editable install).
_PACKAGE = Path(__file__).resolve().parent.parent  # smnn_pin/, above this robot/ package
ROBOTS_DIR = next(
    (d for d in (_PACKAGE / "robots", _PACKAGE.parent / "robots") if (d / "two_link_wai2003.urdf").is_file()),
    _PACKAGE / "robots",
)

#: example-robot-data arms whose loader declares a free flyer but that are
#: table-mounted arms: we load their URDF with a fixed base.
_FIXED_BASE_ARMS = {"so100", "so101"}


# Pinocchio joint models we accept, by short name. "RUB" are continuous
def shipped_robots() -> list[str]:
    """Names of the URDFs shipped in ``robots/``."""
    return sorted(p.stem for p in ROBOTS_DIR.glob("*.urdf"))


def example_robot_data_arms() -> list[str]:
    """Names of the example-robot-data robots with a fixed base (arms, pendulums)."""
    return sorted(
        name
        for name, loader in robots_loader.ROBOTS.items()
        if not getattr(loader, "free_flyer", False) or name in _FIXED_BASE_ARMS
    )


def _valid_names() -> list[str]:
    return shipped_robots() + example_robot_data_arms()


def _read_sidecar(path: Path) -> dict[str, Any]:
    sidecar = path.with_suffix(".json")
    if sidecar.is_file():
        data: dict[str, Any] = json.loads(sidecar.read_text())
        return data
    return {}


def _lock(
    model: pin.Model, q_full: np.ndarray, locked: Iterable[str], lock_values: Mapping[str, float]
) -> tuple[pin.Model, np.ndarray, np.ndarray]:
    """Reduce ``model`` by locking joints; returns (reduced, q_lock_full, q_home_reduced)."""
    locked = list(locked)
    names = [model.names[i] for i in range(1, model.njoints)]
    q_lock = np.array(q_full, dtype=float)
    for joint_name in list(locked) + list(lock_values):
        if joint_name not in names:
            raise JointNameError(joint_name, names)
    for joint_name, value in lock_values.items():
        joint = model.joints[model.getJointId(joint_name)]
        if joint.nq != 1:
            raise ConfigurationError(f"Cannot set a scalar lock value on joint '{joint_name}'")
        q_lock[joint.idx_q] = float(value)
    if not locked:
        return model, q_lock, q_lock
    ids = [model.getJointId(n) for n in locked]
    reduced = pin.buildReducedModel(model, ids, q_lock)
    pieces = []
    for i in range(1, reduced.njoints):
        joint = model.joints[model.getJointId(reduced.names[i])]
        pieces.append(q_lock[joint.idx_q : joint.idx_q + joint.nq])
    q_home = np.concatenate(pieces) if pieces else np.zeros(0)
    return reduced, q_lock, q_home


def chain_joints(model: pin.Model, tip: str, base: str | None = None) -> list[str]:
    """The joints on the path from the root (or from below the link ``base``) to the link ``tip``.

    Args:
        model: The full model.
        tip: A link (URDF ``<link>``) name.
        base: A link on the path from the root to ``tip``; the chain starts with the first
            joint below it. None: the root.

    Returns:
        Joint names, root first.

    Raises:
        FrameNameError: ``tip`` or ``base`` is not a link (lists the links).
        ConfigurationError: ``base`` is not on the root-to-tip path, or no joint lies between them.
    """
    links = {f.name: f for f in model.frames if f.type == pin.FrameType.BODY}

    def link(name: str, what: str) -> Any:
        if name not in links:
            others = sorted({str(f.type) for f in model.frames if f.name == name})
            if others:
                raise ConfigurationError(f'{what} "{name}" is a {"/".join(others)} frame, not a link')
            err = FrameNameError(name, sorted(links))
            err.args = (f'{what} "{name}" is not a link of the model; links are {sorted(links)}',)
            raise err
        return links[name]

    path = list(model.supports[link(tip, "tip").parentJoint])[1:]  # joint ids, root first
    if base is not None:
        above = link(base, "base").parentJoint
        if above != 0 and above not in path:
            raise ConfigurationError(f'Link "{base}" is not on the path from the root to the tip "{tip}"')
        path = path[path.index(above) + 1 :] if above in path else path
    if not path:
        start = f'link "{base}"' if base is not None else "the root"
        raise ConfigurationError(f'No joint moves the link "{tip}" relative to {start}: nothing to control')
    return [model.names[j] for j in path]


def load_robot(
    spec: str | Path,
    *,
    locked_joints: Sequence[str] = (),
    lock_values: Mapping[str, float] | None = None,
    package_dirs: Sequence[str | Path] = (),
    end_effector: str | None = None,
    tip: str | None = None,
    base: str | None = None,
    balance_inertia: bool = False,
) -> Robot:
    """Load a fixed-base robot.

    Args:
        spec: A path to a URDF file; the name of a URDF shipped in ``robots/``
            (e.g. ``two_link_wai2003``); or an example-robot-data name
            (``ur5``, ``panda``, ``z1``, ``xarm7``, ``so101``, ...).
        locked_joints: Joints to lock (Pinocchio reduced model), e.g. Panda's fingers.
        lock_values: Positions for locked joints; others are held at the
            robot's home posture (SRDF reference posture, else neutral).
        package_dirs: Extra folders for ``package://`` mesh URIs (a URDF's own
            folder and its parent are always searched).
        end_effector: End-effector frame name (default: the tip, else guessed from the last joint).
        tip: Control one chain of a tree: the joints on the path from the root to this link;
            every other joint is locked at its home value (Pinocchio's reduced model).
        base: With ``tip``: the chain starts below this link (its joints above are locked too).
        balance_inertia: Give each moving link whose principal moments break the triangle inequality
            the smallest change that makes it valid (:mod:`~smnn_pin.robot.balance`; the robot's
            ``balanced_inertia`` lists them, and a warning once); False: such a URDF is refused.

    Returns:
        The robot.

    Raises:
        RobotNotFoundError: Unknown name (the message lists the valid ones).
        URDFError: Missing or malformed URDF.
        UnsupportedModelError: Floating base, unsupported joint, no joint, or
            moving links without inertial data (M(q) singular).
        JointNameError: A joint to lock does not exist.
        FrameNameError: ``tip`` or ``base`` is not a link.
    """
    if base is not None and tip is None:
        raise ConfigurationError("base needs tip (the chain runs from below the base to the tip link)")
    lock_values = dict(lock_values or {})
    text = str(spec)
    path = Path(text).expanduser()
    sidecar: dict[str, Any] = {}
    if isinstance(spec, Path) or text.endswith(".urdf") or path.is_file():
        urdf_path = path.resolve()
        check_urdf(urdf_path)
        dirs = [Path(p).resolve() for p in package_dirs] + [urdf_path.parent, urdf_path.parent.parent]
        dirs += _package_roots(urdf_path)
        name, source = urdf_path.stem, str(urdf_path)
        sidecar = _read_sidecar(urdf_path)
        model = _build_from_urdf(urdf_path, dirs)
        q_full = pin.neutral(model)
    elif text in shipped_robots():
        urdf_path = ROBOTS_DIR / f"{text}.urdf"
        check_urdf(urdf_path)
        dirs = [Path(p).resolve() for p in package_dirs] + [ROBOTS_DIR, ROBOTS_DIR.parent]
        name, source = text, text
        sidecar = _read_sidecar(urdf_path)
        model = _build_from_urdf(urdf_path, dirs)
        q_full = pin.neutral(model)
    elif text in example_robot_data_arms():
        model, q_full, urdf_path, share = example_robot_data_model(robots_loader.ROBOTS[text])
        dirs = [Path(p).resolve() for p in package_dirs] + [share]
        name, source = text, f"example-robot-data:{text}"
    else:
        raise RobotNotFoundError(text, _valid_names())

    if "gravity" in sidecar:
        model.gravity.linear = np.asarray(sidecar["gravity"], dtype=float)
    if "armature" in sidecar:  # the motors' rotor inertia through the gears: no URDF tag says it
        model.armature = np.broadcast_to(np.asarray(sidecar["armature"], dtype=float), (model.nv,)).copy()
    full_model = pin.Model(model)
    if tip is not None:
        chain = set(chain_joints(model, tip, base))
        user = set(locked_joints)
        names = [model.names[i] for i in range(1, model.njoints)]
        for joint_name in user - set(names):
            raise JointNameError(joint_name, names)
        locked_joints = [n for n in names if n not in chain or n in user]
    reduced, q_lock, q_home = _lock(model, q_full, locked_joints, lock_values)
    if not isinstance(balance_inertia, bool):
        raise ConfigurationError(f"balance_inertia must be True or False, got {balance_inertia!r}")
    balanced = balance_links([full_model, reduced], urdf_path) if balance_inertia else []
    check_simulable(reduced, name, q_home, urdf_path, {b.link: b.inertia for b in balanced})
    warn_balanced(name, balanced)
    return Robot(
        reduced,
        name=name,
        source=source,
        urdf_path=urdf_path,
        package_dirs=dirs,
        full_model=full_model,
        locked_joints=locked_joints,
        q_lock=q_lock,
        q_home=q_home,
        end_effector=end_effector or tip or sidecar.get("end_effector"),
        tip=tip,
        base=base,
        balance_inertia=balance_inertia,
        balanced_inertia=balanced,
    )


def example_robot_data_model(loader_cls: Any) -> tuple[pin.Model, np.ndarray, Path, Path]:
    """(model, reference posture, URDF path, share folder) of an example-robot-data loader, fixed base.

    The loader's own ``__init__`` also builds the collision and visual geometry (meshes, every
    collision pair: most of a second, seconds for tiago_dual); we need the model and the SRDF
    posture only, which it computes as below (``RobotLoader.__init__``). A loader with its own
    ``__init__`` (one that changes the model) is run as it is.
    """
    own_init = any("__init__" in c.__dict__ for c in loader_cls.__mro__ if c not in (RobotLoader, object))
    if own_init or not loader_cls.urdf_filename or loader_cls.sdf_filename:
        fixed = type(f"Fixed{loader_cls.__name__}", (loader_cls,), {"free_flyer": False})
        loader = fixed()
        model = pin.Model(loader.robot.model)
        q0 = np.array(loader.robot.q0, dtype=float)
        return model, q0, Path(loader.df_path).resolve(), Path(loader.model_path).resolve().parent.parent
    rel = str(Path(loader_cls.path) / loader_cls.urdf_subpath / loader_cls.urdf_filename)
    model_path = loader_cls.model_path or getModelPath(rel, False)
    df_path = Path(model_path) / rel
    model = pin.buildModelFromUrdf(str(df_path))
    q0 = pin.neutral(model)
    if loader_cls.srdf_filename:
        srdf = Path(model_path) / loader_cls.path / loader_cls.srdf_subpath / loader_cls.srdf_filename
        q0 = readParamsFromSrdf(
            model, str(srdf), False, loader_cls.has_rotor_parameters, loader_cls.ref_posture
        )
    return model, np.array(q0, dtype=float), df_path.resolve(), Path(model_path).resolve().parent.parent


def _package_roots(path: Path) -> list[Path]:
    """Folders holding the packages of the URDF's ``package://NAME/...`` URIs.

    For each NAME, the parent of every ancestor folder of the URDF called NAME
    (the usual ``NAME/urdf/robot.urdf`` layout).
    """
    names = set(re.findall(r"package://([^/\"']+)/", path.read_text(errors="replace")))
    roots = []
    for ancestor in path.parents:
        if ancestor.name in names and ancestor.parent not in roots:
            roots.append(ancestor.parent)
    return roots


def _build_from_urdf(path: Path, package_dirs: Sequence[Path]) -> pin.Model:
    try:
        return pin.buildModelFromUrdf(str(path))
    except Exception as err:  # Pinocchio raises ValueError/RuntimeError with parser text
        raise URDFError(str(path), f"Pinocchio cannot build a model: {err}") from err
