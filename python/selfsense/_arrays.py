"""Converting array arguments so that every failure names the argument.

``numpy.asarray`` raises bare messages ("setting an array element with a sequence",
"could not convert string to float", "shape mismatch ...") and silently drops the
imaginary part of complex values cast to float (a ``ComplexWarning``). These helpers
re-raise with the parameter's name and refuse the lossy cast.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from selfsense.errors import ParameterError, ParameterTypeError, ShapeError

#: Largest array (elements) the solve and identification functions accept: their inputs
#: are copied to contiguous memory, and 2^32 complex values already need 64 GiB.
MAX_ELEMENTS = 2**32


def as_array(name: str, x: Any, dtype: type) -> np.ndarray:
    """``numpy.asarray(x, dtype)``; a ``TypeError``/``ValueError`` naming ``name`` if the
    values do not convert (ragged lists, strings, objects, complex values for a real dtype).

    Parameters
    ----------
    name : str
        The parameter's name, as the caller spells it.
    x : array_like
        The argument.
    dtype : type
        ``numpy.float64`` or ``numpy.complex128``.

    Returns
    -------
    ndarray
        ``x`` as an array of ``dtype`` (no copy where none is needed).
    """
    try:
        if np.dtype(dtype).kind == "f" and np.iscomplexobj(x):
            raise TypeError("complex values where real ones are needed")
        a: np.ndarray = np.asarray(x, dtype=dtype)
    except (TypeError, ValueError) as e:
        cls = ParameterTypeError if isinstance(e, TypeError) else ParameterError
        raise cls(
            f"{name}: cannot convert to a {np.dtype(dtype).name} array: {e}", parameter=name
        ) from None
    if a.size > MAX_ELEMENTS:  # e.g. a zero-stride broadcast view: a copy would not fit
        raise ShapeError(
            f"{name}: {a.size} elements is more than the {MAX_ELEMENTS} this function takes",
            parameter=name,
            value=a.size,
        )
    return a


def broadcast_shapes(names: tuple[str, str], a: np.ndarray, b: np.ndarray) -> tuple[int, ...]:
    """The broadcast shape of ``a`` and ``b``; a ``ValueError`` naming both if they do not
    broadcast.

    Parameters
    ----------
    names : tuple of str
        The two parameters' names.
    a, b : ndarray
        The arrays.

    Returns
    -------
    tuple of int
        The broadcast shape.
    """
    try:
        return np.broadcast_shapes(a.shape, b.shape)
    except ValueError:
        raise ShapeError(
            f"shape mismatch: {names[0]} (shape {a.shape}) and {names[1]} (shape {b.shape}) "
            "do not broadcast against each other",
            parameter=names[1],
        ) from None
