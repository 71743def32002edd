"""Build of smnn_pin's compiled kernels (smnn_pin/_kernels.cpp) against the installed pin wheel.

Everything else is in pyproject.toml. The extension is compiled against the headers and
shared libraries that the ``pin`` wheel ships (its cmeel prefix: Pinocchio, Boost.Python)
plus Eigen's headers from ``cmeel-eigen``, with the compile definitions of Pinocchio's
CMake target ``pinocchio::pinocchio_default`` so that it calls the wheel's own explicit
instantiations (``libpinocchio_default``), the code ``pin.aba`` and ``pin.crba`` run.
So pip must build without isolation, in the environment the package will run in
(``make`` does: ``pip install --no-deps --no-build-isolation -e .``).
"""

from __future__ import annotations

import sys
import sysconfig
from pathlib import Path

from setuptools import Extension, setup


def cmeel_prefix() -> Path:
    """The cmeel prefix of the installed pin wheel (include/, lib/)."""
    for base in (sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]):
        prefix = Path(base) / "cmeel.prefix"
        if (prefix / "include" / "pinocchio").is_dir():
            break
    else:
        sys.exit(
            "smnn_pin: building the compiled kernels needs the pin wheel (Pinocchio's headers) and "
            "cmeel-eigen installed first, and pip's --no-build-isolation (see the Makefile)"
        )
    if not (prefix / "include" / "eigen3" / "Eigen").is_dir():
        sys.exit("smnn_pin: building the compiled kernels needs Eigen's headers: pip install cmeel-eigen")
    return prefix


PREFIX = cmeel_prefix()
try:
    import numpy
except ImportError:
    sys.exit("smnn_pin: building the compiled kernels needs numpy installed first (its C headers)")
PY_TAG = f"{sys.version_info.major}{sys.version_info.minor}"

kernels = Extension(
    "smnn_pin._kernels",
    sources=["smnn_pin/_kernels.cpp"],
    include_dirs=[str(PREFIX / "include"), str(PREFIX / "include" / "eigen3"), numpy.get_include()],
    library_dirs=[str(PREFIX / "lib")],
    runtime_library_dirs=[str(PREFIX / "lib")],
    libraries=["pinocchio_default", f"boost_python{PY_TAG}"],
    define_macros=[
        # pinocchio::pinocchio_headers and pinocchio_default (lib/cmake/pinocchio/pinocchioTargets.cmake)
        ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None),
        ("PINOCCHIO_WITH_COLLISION", None),
        ("BOOST_MPL_LIMIT_LIST_SIZE", "30"),
        ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
        ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None),
        ("BOOST_FUSION_INVOKE_MAX_ARITY", "12"),
    ],
    # No -march: the module runs on any x86-64 the wheel runs on. No fused multiply-add: every
    # elementwise operation rounds as numpy's does.
    extra_compile_args=["-std=c++17", "-O2", "-fopenmp", "-ffp-contract=off", "-Wno-deprecated-declarations"],
    extra_link_args=["-fopenmp"],
    language="c++",
)

setup(ext_modules=[kernels])
