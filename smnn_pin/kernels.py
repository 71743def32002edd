"""Which implementation runs the per-sample hot loops: the compiled kernels or numpy.

The plant's RK4 substeps (ABA per stage, friction, disturbance), the nominal
model's batched CRBA, the SMNN's RBF network with its adaptation laws (Eqs. 8,
17-20), the SMNNs' whole law, member by member
(:mod:`~smnn_pin.controllers.compiled_law`), and computed torque's law for a single
member (:class:`~smnn_pin.controllers.ComputedTorque`) have two implementations of the same
operations in the same order:

* ``compiled``: :mod:`smnn_pin._kernels`, a small C++ extension (Boost.Python, the
  binding stack of the ``pin`` wheel itself) built at install against the wheel's
  Pinocchio; one call per controller sample instead of one per RK4 stage.
* ``numpy``: the Python reference (:class:`~smnn_pin.plants.PlantBatch`'s RK4 with
  ``pin.aba`` / ``pin.abaInParallel``, ``pin.crba`` per member,
  :func:`~smnn_pin.controllers.rbf.evaluate`,
  :func:`~smnn_pin.controllers.smnn.adaptation_rates` and the SMNN classes' own law).

They agree to rounding (the tests hold them to 1e-12 of the state; on the machines
measured the plant and CRBA agree bit for bit, the network to a few units in the last
place, as its sums run in another order than numpy's BLAS and ``exp`` is libm's). The
environment variable ``SMNN_PIN_KERNEL`` chooses: ``auto`` (default: compiled when
built, else numpy with a warning), ``compiled`` (an error if it was not built) or
``numpy``. Every result file records the one that ran (``config["kernel"]``).

The build writes ``_build_info.json`` beside the extension: the ``pin`` version it was
compiled against, and whether it was built at all (no compiler: why not). Before the
extension is imported, that version is compared with the running ``pin``: the
extension links against ``pin``'s C++ libraries, whose ABI changes between releases,
so a mismatch (or a missing record) means the numpy path, never a crash or a silent
mismatch. Under ``auto`` the first use then prints one line naming the reason.
"""

from __future__ import annotations

import contextlib
import json
import os
import warnings
from importlib import metadata
from pathlib import Path
from types import ModuleType
from typing import Iterator

import pinocchio

from .exceptions import ConfigurationError

CHOICES = ("auto", "compiled", "numpy")
ENV = "SMNN_PIN_KERNEL"

BUILD_INFO = Path(__file__).with_name("_build_info.json")

_forced: str | None = None
_warned = False


class KernelFallbackWarning(UserWarning):
    """The compiled kernels cannot run here; the numpy path does (the message says why)."""


def running_pin() -> str:
    """The version of the ``pin`` distribution that runs (Pinocchio's own if not installed by pip)."""
    try:
        return metadata.version("pin")
    except metadata.PackageNotFoundError:
        return str(pinocchio.__version__)


def _load() -> tuple[ModuleType | None, str]:
    """The extension if it was built for the running pin, else None and why (one clause)."""
    try:
        info = json.loads(BUILD_INFO.read_text())
    except FileNotFoundError:
        return None, f"have no build record ({BUILD_INFO.name}): reinstall smnn_pin to build them"
    except (OSError, ValueError) as exc:
        return None, f"have an unreadable build record ({BUILD_INFO.name}: {exc})"
    if not info.get("kernels"):
        return None, f"were not built at install ({info.get('reason') or 'no reason recorded'})"
    built, running = info.get("pin"), running_pin()
    if built != running:
        return None, (
            f"were built against pin {built} but pin {running} is installed "
            "(reinstall smnn_pin to rebuild them)"
        )
    try:
        # pinocchio, imported above, has loaded pin's libraries, which the extension finds by soname
        from . import _kernels  # type: ignore[attr-defined]
    except ImportError as exc:
        return None, f"do not load ({exc})"
    return _kernels, ""


_MODULE, _LOAD_ERROR = _load()


def requested() -> str:
    """The requested kernel: :func:`use`'s, else ``$SMNN_PIN_KERNEL``, else ``auto``.

    Raises:
        ConfigurationError: ``$SMNN_PIN_KERNEL`` is not one of :data:`CHOICES`.
    """
    choice = _forced if _forced is not None else os.environ.get(ENV, "auto").strip().lower() or "auto"
    if choice not in CHOICES:
        raise ConfigurationError(f"{ENV} must be one of {', '.join(CHOICES)}; got {choice!r}")
    return choice


def compiled() -> ModuleType | None:
    """The compiled module if it is to be used now, else None (the numpy path).

    Raises:
        ConfigurationError: ``compiled`` requested but the extension is not built.
    """
    global _warned
    choice = requested()
    if choice == "numpy":
        return None
    if _MODULE is None:
        if choice == "compiled":
            raise ConfigurationError(f"{ENV}=compiled, but smnn_pin's compiled kernels {_LOAD_ERROR}")
        if not _warned:
            # One line (no source line under it): the numpy path runs, and why.
            warnings.warn_explicit(
                f"the numpy path runs (same numbers, 2-4x slower): the compiled kernels "
                f"{_LOAD_ERROR}. Set {ENV}=numpy to choose it explicitly.",
                KernelFallbackWarning,
                filename="smnn_pin.kernels",
                lineno=0,
                module="smnn_pin.kernels",
            )
            _warned = True
        return None
    return _MODULE


def why_not() -> str:
    """Why the compiled kernels cannot run here ('' when they can)."""
    return _LOAD_ERROR


def module() -> ModuleType | None:
    """The built extension whatever is requested, or None.

    For objects that chose it with :func:`compiled` and keep only that choice (a module
    cannot be copied or pickled with them).
    """
    return _MODULE


def active() -> str:
    """``"compiled"`` or ``"numpy"``: what runs now (for result files)."""
    return "numpy" if compiled() is None else "compiled"


@contextlib.contextmanager
def use(choice: str) -> Iterator[None]:
    """Run a block with the kernel ``choice`` (one of :data:`CHOICES`), e.g. in tests.

    Objects built inside the block keep the implementation they chose.
    """
    global _forced
    if choice not in CHOICES:
        raise ConfigurationError(f"kernel must be one of {', '.join(CHOICES)}; got {choice!r}")
    before, _forced = _forced, choice
    try:
        yield
    finally:
        _forced = before
