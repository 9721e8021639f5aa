"""Checks of what the Python API is given: arrays of the right shape, kind and values, or one line.

Compiled code does no bounds checks, so every public function that hands arrays to it
checks them first with :func:`check_array` (and the other helpers here) and raises
:class:`~modeshift.errors.InputError` with one line ``<name>: got <what>; allowed:
<what is allowed>``.  A check returns the array as the compiled code wants it
(C-contiguous, of the right dtype), so the caller passes on exactly what was checked.

The kinds of array:

* ``"float"``: real numbers (any integer or floating dtype; not bool, complex,
  strings or objects), returned as ``float64``;
* ``"bool"``: ``bool`` (or integers that are all 0 or 1), returned as ``bool``;
* ``"int"``: whole numbers (integer dtype, or floats that are whole), returned as ``int64``.
"""

from __future__ import annotations

import numbers
from typing import Any

import numpy as np

from .errors import InputError

__all__ = ["check_array", "check_int", "check_type", "check_sample_time", "describe"]

_KINDS = {"float": "real numbers", "bool": "booleans", "int": "whole numbers"}


def describe(value: Any) -> str:
    """A short description of ``value`` for an error message (its shape and dtype, not its contents).

    Parameters
    ----------
    value : object
        Anything.
    """
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    if value is None or isinstance(value, (bool, numbers.Number)):
        return repr(value)
    tn = type(value).__name__
    return f"{'an' if tn[:1].lower() in 'aeiou' else 'a'} {tn}"


def _c(arr: np.ndarray, dtype: Any) -> np.ndarray:
    # np.ascontiguousarray would make a 0-d array 1-d
    return np.asarray(arr, dtype=dtype, order="C")


def _shape_text(shape: tuple[int | None, ...]) -> str:
    dims = ["any" if s is None else str(s) for s in shape]
    return "(" + ", ".join(dims) + ("," if len(shape) == 1 else "") + ")"


def _fits(got: tuple[int, ...], shape: tuple[int | None, ...]) -> bool:
    return len(got) == len(shape) and all(s is None or g == s for g, s in zip(got, shape, strict=True))


def check_array(value: Any, name: str, *, shape: tuple[int | None, ...], kind: str = "float", finite: bool = False,
                allow_nan: bool = False, lo: float | None = None, hi: float | None = None,
                what: str = "") -> np.ndarray:
    """``value`` as a C-contiguous array of exactly ``shape`` and ``kind``, or :class:`InputError`.

    Parameters
    ----------
    value : array_like
        What the caller was given.
    name : str
        Its name in the message (``command.T_m_Nm``).
    shape : tuple of int or None
        The exact shape required (no broadcasting: a length-1 array for a batch of 3 is refused);
        ``None`` in an axis: any length there.
    kind : {"float", "bool", "int"}
        The kind of entries (module docstring).
    finite : bool
        Refuse NaN and infinities (``allow_nan`` lets NaN through, e.g. "none").
    allow_nan : bool
        With ``finite``, NaN is allowed (infinities are not).
    lo, hi : float, optional
        Inclusive range of the entries: NaN is outside every range (unless ``allow_nan``).
    what : str
        What one entry is, for the message (``"one per scenario of the batch"``).

    Returns
    -------
    ndarray
        ``float64``, ``bool`` or ``int64``, C-contiguous, of shape ``shape``.

    Raises
    ------
    InputError
        One line naming ``name``, what it got and what is allowed.

    Examples
    --------
    >>> check_array([1.0, 2.0], "x", shape=(2,)).dtype
    dtype('float64')
    >>> try:
    ...     check_array([1.0], "x", shape=(2,))
    ... except InputError as e:
    ...     print(e)
    x: got an array of shape (1,) and dtype float64; allowed: an array of shape (2,) of real numbers
    """
    if kind not in _KINDS:
        raise ValueError(f"kind: got {kind!r}; allowed: {', '.join(_KINDS)}")

    def allowed() -> str:  # built only for a message: the checks of a valid array cost no string formatting
        text = f"an array of shape {_shape_text(shape)} of {_KINDS[kind]}"
        if what:
            text += f", {what}"
        if lo is not None or hi is not None:
            text += f", each in [{'-inf' if lo is None else f'{lo:g}'}, {'inf' if hi is None else f'{hi:g}'}]"
        elif finite:
            text += ", each finite" + (" or NaN" if allow_nan else "")
        return text

    try:
        arr = np.asarray(value)
    except (ValueError, TypeError, OverflowError):  # ragged nesting and the like
        raise InputError(f"{name}: got {describe(value)}; allowed: {allowed()}", field=name) from None
    if not _fits(arr.shape, tuple(shape)):
        raise InputError(f"{name}: got {describe(arr)}; allowed: {allowed()}", field=name)
    dk = arr.dtype.kind
    if kind == "float":
        if dk not in "iuf":
            raise InputError(f"{name}: got {describe(arr)}; allowed: {allowed()}", field=name)
        out = _c(arr, np.float64)
    elif kind == "bool":
        if dk == "b":
            out = _c(arr, np.bool_)
        elif dk in "iu" and np.all((arr == 0) | (arr == 1)):
            out = _c(arr != 0, np.bool_)
        else:
            raise InputError(f"{name}: got {describe(arr)}; allowed: {allowed()}", field=name)
    else:
        if dk in "iu":
            out = _c(arr, np.int64)
        elif dk == "f":
            with np.errstate(invalid="ignore"):
                bad = ~np.isfinite(arr) | (arr != np.round(arr)) | (np.abs(arr) >= 2**62)
            _refuse_first(bad, arr, name, allowed, float)
            out = _c(arr, np.int64)
        else:
            raise InputError(f"{name}: got {describe(arr)}; allowed: {allowed()}", field=name)
    if kind == "float" and (finite or lo is not None or hi is not None):
        bad = ~np.isfinite(out) if finite else np.zeros(out.shape, dtype=bool)
        if lo is not None or hi is not None:
            bad |= np.isnan(out)  # NaN is in no range (unless allowed)
        if allow_nan:
            bad &= ~np.isnan(out)
        _refuse_first(_outside(out, lo, hi, bad), out, name, allowed, float)
    elif kind == "int" and (lo is not None or hi is not None):
        _refuse_first(_outside(out, lo, hi, np.zeros(out.shape, dtype=bool)), out, name, allowed, int)
    return out


def _outside(arr: np.ndarray, lo: float | None, hi: float | None, bad: np.ndarray) -> np.ndarray:
    """``bad`` with the entries of ``arr`` below ``lo`` or above ``hi`` (each bound if given) marked too."""
    if lo is not None:
        bad |= arr < lo
    if hi is not None:
        bad |= arr > hi
    return bad


def _refuse_first(bad: np.ndarray, arr: np.ndarray, name: str, allowed: Any, as_number: type) -> None:
    """:class:`InputError` naming the first entry of ``arr`` marked in ``bad`` (shown as ``as_number``), if any."""
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0]) if arr.ndim else ()
        at = f" at {list(idx)}" if idx else ""
        got = repr(float(arr[idx])) if as_number is float else str(int(arr[idx]))
        raise InputError(f"{name}: got {got}{at}; allowed: {allowed()}", field=name)


def check_int(value: Any, name: str, *, lo: int, hi: int, none_ok: bool = False) -> int | None:
    """``value`` as a Python int in ``[lo, hi]`` (``None`` passes with ``none_ok``), or :class:`InputError`.

    Parameters
    ----------
    value : object
        An integer (``bool`` and floats are refused, a whole ``numpy`` integer passes).
    name : str
        Its name in the message.
    lo, hi : int
        Inclusive range.
    none_ok : bool
        ``None`` is allowed (and returned).
    """
    if value is None and none_ok:
        return None
    allowed = f"an integer from {lo} to {hi}" + (" or None" if none_ok else "")
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{name}: got {describe(value)}; allowed: {allowed}", field=name)
    v = int(value)
    if not lo <= v <= hi:
        raise InputError(f"{name}: got {v}; allowed: {allowed}", field=name)
    return v


def check_type(value: Any, name: str, types: type | tuple[type, ...], allowed: str) -> Any:
    """``value`` if it is an instance of ``types``, else :class:`InputError` (``allowed`` says what is).

    Parameters
    ----------
    value : object
        What the caller was given.
    name : str
        Its name in the message.
    types : type or tuple of type
        The accepted types.
    allowed : str
        What is allowed, in words.
    """
    if not isinstance(value, types):
        raise InputError(f"{name}: got {describe(value)}; allowed: {allowed}", field=name)
    return value


def check_sample_time(value: Any, name: str = "Ts") -> float:
    """``value`` as a sample time: one finite number > 0 (s), or :class:`InputError`.

    Parameters
    ----------
    value : object
        What the caller was given.
    name : str
        Its name in the message.
    """
    allowed = "a finite sample time > 0, s"
    try:
        arr = np.asarray(value)
    except (ValueError, TypeError, OverflowError):
        raise InputError(f"{name}: got {describe(value)}; allowed: {allowed}", field=name) from None
    if arr.shape != () or arr.dtype.kind not in "iuf":
        raise InputError(f"{name}: got {describe(value)}; allowed: {allowed}", field=name)
    v = float(arr)
    if not (np.isfinite(v) and v > 0.0):
        raise InputError(f"{name}: got {v!r}; allowed: {allowed}", field=name)
    return v
