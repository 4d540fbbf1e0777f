"""Lanes: every law is written once and flies one vehicle or many.

A *lane* is one vehicle's value of a quantity: a Python ``float`` (or ``bool``) when one vehicle
flies, a numpy array of ``N`` when ``N`` fly side by side in one model. The laws (the passive
moments, the PID, the throttle law, mass depletion) take a backend ``xp`` and use only ``+ - * /``,
comparisons, ``&`` / ``|`` and the functions below, so the same source runs on floats (cheap: a
single flight is dominated by per-call overhead, and Python float arithmetic is several times
cheaper than numpy's on one element) and on arrays (one numpy call for all vehicles).

Both backends give bit-identical results lane by lane: IEEE arithmetic is the same in Python and
numpy; ``where``/``minimum``/``maximum`` select without arithmetic; ``sin``, ``cos`` and ``sqrt``
agree (numpy uses the C library here, checked in ``tests/test_engine.py``), and ``exp``, ``expm1``,
``log``, ``power`` and ``hypot``, where numpy's own SIMD kernels may differ from the C library in
the last bit, are evaluated by the C library element by element on arrays too. ``minimum`` and
``maximum`` follow numpy's rules on floats as well (NaN wins; of two equal values, the second).
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np


class Scalar:
    """The backend of one vehicle: lanes are Python floats and bools."""

    sin = staticmethod(math.sin)
    cos = staticmethod(math.cos)
    sqrt = staticmethod(math.sqrt)
    exp = staticmethod(math.exp)
    expm1 = staticmethod(math.expm1)
    abs = staticmethod(abs)

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return a if cond else b

    # numpy's rules, signed zeros and NaN included: ``b`` unless ``a`` is strictly beyond it or NaN
    @staticmethod
    def minimum(a: float, b: float) -> float:
        return a if (a < b or a != a) else b

    @staticmethod
    def maximum(a: float, b: float) -> float:
        return a if (a > b or a != a) else b

    @staticmethod
    def power(x: float, p: float) -> float:
        return math.pow(x, p)

    log = staticmethod(math.log)
    hypot = staticmethod(math.hypot)
    atan2 = staticmethod(math.atan2)
    asin = staticmethod(math.asin)

    @staticmethod
    def logical_not(a: Any) -> bool:
        return not a

    @staticmethod
    def any(a: Any) -> bool:
        return bool(a)


def _elementwise(f):
    def apply(x: Any) -> Any:
        x = np.asarray(x, dtype=float)
        return np.fromiter(map(f, x.tolist()), dtype=float, count=x.size).reshape(x.shape)

    return staticmethod(apply)


def _elementwise2(f):
    def apply(x: Any, y: Any) -> Any:
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        return np.fromiter(map(f, x.ravel().tolist(), y.ravel().tolist()), dtype=float, count=x.size).reshape(x.shape)

    return staticmethod(apply)


class Array:
    """The backend of several vehicles: lanes are numpy arrays of one value per vehicle."""

    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    exp = _elementwise(math.exp)  # the C library's, as Scalar's (numpy's kernel differs in the last bit)
    expm1 = _elementwise(math.expm1)
    log = _elementwise(math.log)  # the C library's too (numpy may use its own SIMD kernels)
    power = _elementwise2(math.pow)
    hypot = _elementwise2(math.hypot)
    atan2 = _elementwise2(math.atan2)
    asin = _elementwise(math.asin)
    abs = staticmethod(np.abs)
    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    logical_not = staticmethod(np.logical_not)

    @staticmethod
    def any(a: Any) -> bool:
        return bool(a.any())  # the method: half the cost of np.any's dispatch on small arrays


def backend(n: int) -> Any:
    """The backend for ``n`` vehicles."""
    return Scalar if n == 1 else Array


def lane(values: Sequence[Any], dtype: type = float) -> Any:
    """The lane of one value per vehicle: the value itself for one vehicle, an array for several."""
    if len(values) == 1:
        return dtype(values[0])
    return np.array(values, dtype=dtype)


def clip(xp: Any, x: Any, lo: Any, hi: Any) -> Any:
    """``x`` limited to ``[lo, hi]`` (``min(max(x, lo), hi)``, as ``numpy.clip``)."""
    return xp.minimum(xp.maximum(x, lo), hi)


def item(value: Any, i: int) -> Any:
    """Vehicle ``i``'s value of a lane (a float lane has only vehicle 0)."""
    return value[i] if isinstance(value, np.ndarray) else value
