"""Loading pickled `.npy` files (poselib SkeletonMotion and friends) without running arbitrary code.

`numpy.load(path, allow_pickle=True)` would execute any global a crafted file names (`os.system` through
`__reduce__`). This module reads the `.npy` header itself and unpickles the payload with an unpickler that
admits only containers (dict, OrderedDict, list, tuple), Python scalars and numpy arrays / dtypes / scalars.
Anything else raises `DataError` naming the file and the refused global.
"""

from __future__ import annotations

import io
import pickle
from pathlib import Path
from typing import Any

import numpy as np
from numpy.lib import format as npy_format

from physhsi.errors import DataError

# (module, name) pairs the unpickler may resolve. numpy 1.x pickles name `numpy.core.multiarray`, numpy 2.x
# `numpy._core.multiarray`; both resolve to the same reconstruct helpers.
_NUMPY_GLOBALS = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("numpy.core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,  # type: ignore[attr-defined]
    ("numpy._core.multiarray", "_reconstruct"): np._core.multiarray._reconstruct,  # type: ignore[attr-defined]
    ("numpy.core.multiarray", "scalar"): np._core.multiarray.scalar,  # type: ignore[attr-defined]
    ("numpy._core.multiarray", "scalar"): np._core.multiarray.scalar,  # type: ignore[attr-defined]
}
_BUILTIN_GLOBALS: dict[tuple[str, str], Any] = {
    ("collections", "OrderedDict"): __import__("collections").OrderedDict,
    ("builtins", "dict"): dict,
    ("builtins", "list"): list,
    ("builtins", "tuple"): tuple,
    ("builtins", "int"): int,
    ("builtins", "float"): float,
    ("builtins", "bool"): bool,
    ("builtins", "str"): str,
    ("builtins", "complex"): complex,
}
ALLOWED_GLOBALS: dict[tuple[str, str], Any] = {**_NUMPY_GLOBALS, **_BUILTIN_GLOBALS}


class _RestrictedUnpickler(pickle.Unpickler):
    """An unpickler whose `find_class` admits only `ALLOWED_GLOBALS`."""

    def __init__(self, file: io.BufferedIOBase, source: str) -> None:
        super().__init__(file)
        self._source = source

    def find_class(self, module: str, name: str) -> Any:
        try:
            return ALLOWED_GLOBALS[(module, name)]
        except KeyError:
            raise DataError(
                f"{self._source}: refusing to unpickle global '{module}.{name}' "
                "(only dict/list/tuple/scalars/numpy arrays are allowed)"
            ) from None


def safe_loads(data: bytes, source: str = "<bytes>") -> Any:
    """Returns the object unpickled from `data` with the restricted unpickler; `source` names it in errors."""
    try:
        return _RestrictedUnpickler(io.BytesIO(data), source).load()
    except DataError:
        raise
    except Exception as exc:
        raise DataError(f"{source}: corrupt pickle payload ({type(exc).__name__}: {exc})") from exc


def load_npy(path: str | Path) -> Any:
    """Returns the content of a `.npy` file: the array itself, or for a 0-d object array (what
    `np.save(path, dict)` writes) the pickled Python object, unpickled safely."""
    path = Path(path)
    try:
        with path.open("rb") as fh:
            version = npy_format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = npy_format.read_array_header_1_0(fh)
            else:
                shape, fortran, dtype = npy_format.read_array_header_2_0(fh)
            payload = fh.read()
    except OSError as exc:
        raise DataError(f"{path}: cannot read ({exc})") from exc
    except ValueError as exc:
        raise DataError(f"{path}: not a .npy file ({exc})") from exc
    if not dtype.hasobject:
        count = int(np.prod(shape)) if shape else 1
        arr = np.frombuffer(payload, dtype=dtype, count=count)
        return arr.reshape(shape, order="F" if fortran else "C").copy()
    obj = safe_loads(payload, str(path))
    if isinstance(obj, np.ndarray) and obj.dtype == object and obj.shape == ():
        return obj.item()
    return obj
