"""The MJCF text of a spec, with every number exact.

``MjSpec.to_xml`` writes numbers to 6 significant digits, so its text compiles to a slightly
different model: positions, sizes, quaternions, inertias and control ranges differ by up to
3e-6 of their values (2 micrometres in the wall's positions), and the geoms' bounding-volume
tree can come out in another order. MuJoCo's writer has a precision setting, thread-local and
not in its Python bindings: ``_mjPRIVATE__set_xml_precision`` in the MuJoCo library, which its
own tests use. Precision 0 writes each number as the shortest text that reads back as the same
number, and the text then compiles to the same model, field for field (tests/test_model_spec.py
holds this on the pinned MuJoCo).
"""

from __future__ import annotations

import ctypes
import functools
from pathlib import Path

import mujoco

#: MuJoCo's precision that writes each number as the shortest text reading back as itself.
_EXACT = 0
_LIBRARY_NAMES = ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll")


def to_xml(spec: mujoco.MjSpec) -> str:
    """The MJCF text of ``spec``, each number written so that it reads back exactly."""
    library = _library()
    previous = library._mjPRIVATE__get_xml_precision()
    library._mjPRIVATE__set_xml_precision(_EXACT)
    try:
        return spec.to_xml()
    finally:
        library._mjPRIVATE__set_xml_precision(previous)


@functools.cache
def _library() -> ctypes.CDLL:
    folder = Path(mujoco.__file__).parent
    found = [path for pattern in _LIBRARY_NAMES for path in sorted(folder.glob(pattern))]
    if not found:
        raise RuntimeError(f"no MuJoCo library in {folder} to set the MJCF's precision with")
    library = ctypes.CDLL(str(found[0]))
    try:
        library._mjPRIVATE__get_xml_precision.restype = ctypes.c_int
        library._mjPRIVATE__get_xml_precision.argtypes = []
        library._mjPRIVATE__set_xml_precision.restype = None
        library._mjPRIVATE__set_xml_precision.argtypes = [ctypes.c_int]
    except AttributeError:
        raise RuntimeError(
            f"MuJoCo {mujoco.__version__} has no XML precision setting to write exact numbers"
        ) from None
    return library
