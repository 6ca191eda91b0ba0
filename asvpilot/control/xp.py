"""Array namespaces: every control law is written once over ``xp`` and bound twice.

A *kernel* is a plain function whose first argument is a namespace ``xp`` and whose other
arguments are per-axis components (``x, y, psi, u, v, r`` rather than vectors): Python floats
on the scalar path (the service and the offline runner, one vessel), or numpy arrays of shape
(N,) on the batch path (the sweeps, N vessels). The kernel uses only ``+ - * /``,
comparisons, and the functions of the namespace, so the same source runs on both.

How a law is written (the pattern new laws follow, e.g. a state estimator or a reference
model):

1. **Kernels** live in the law's own module (``kinematic``, ``regressor``, ``learning``,
   ``robust``, ``pid``, ``smc``) and take ``xp`` first. Value branches are ``xp.where``,
   ``xp.clip``, ``xp.sign``; there is no ``if`` on a value and no string compare inside.
2. **Options** are chosen when the law is built: a constructor picks which kernel runs (a
   function attribute, a ``bool``) and validates everything once. The step calls what was
   picked.
3. **Parameters** are components too: a float when every vessel shares it (and always on the
   scalar path), an (N,) array when they differ; the kernel does not care which.
4. **State** lives in a small holder (lists of components); the batch only adds ``keep``
   (drop diverged vessels). No arithmetic in the holders.

Where the two bindings give the same bits: the scalar namespace uses ``math`` and the numpy
one numpy's ufuncs. ``+ - * /``, ``sqrt``, ``fmod``, ``abs`` and the ``where`` forms are
correctly rounded (or exact) in both; ``cos`` and ``sin`` agree on this platform;
``tanh`` does not (numpy's SIMD tanh differs from libm's in the last bit for some inputs),
so the robust term, the bend of the kinematic bound and SMC's boundary layer can differ in
the last bit per step. ``tests/sweep/test_batch_equivalence.py`` binds numpy with libm's
``tanh`` to show the rest is bit-equal, and the real bindings to 1e-9.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["NUMPY", "SCALAR", "Namespace", "NumpyNamespace", "ScalarNamespace"]

_PI = math.pi
_TWO_PI = 2.0 * math.pi


class ScalarNamespace:
    """``xp`` for Python floats: ``math`` and conditional expressions."""

    __slots__ = ()
    name = "scalar"
    cos = staticmethod(math.cos)
    sin = staticmethod(math.sin)
    tanh = staticmethod(math.tanh)
    sqrt = staticmethod(math.sqrt)
    abs = staticmethod(abs)
    atan2 = staticmethod(math.atan2)

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        """``a`` where ``cond`` holds, else ``b``."""
        return a if cond else b

    @staticmethod
    def clip(x: Any, lo: Any, hi: Any) -> Any:
        """``hi`` above ``hi``, ``lo`` below ``lo``, else ``x`` (NaN passes through)."""
        return hi if x > hi else (lo if x < lo else x)

    @staticmethod
    def clip_all(xs: Any, los: Any, his: Any) -> list[Any]:
        """:meth:`clip` of every element of three equal-length sequences."""
        return [
            hi if x > hi else (lo if x < lo else x) for x, lo, hi in zip(xs, los, his, strict=True)
        ]

    @staticmethod
    def sign(x: Any) -> Any:
        """1, -1 or 0."""
        return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)

    @staticmethod
    def any3(a: Any, b: Any, c: Any) -> Any:
        """Element-wise ``a or b or c`` of three flags."""
        return a or b or c

    @staticmethod
    def wrap_pi(a: Any) -> Any:
        """Angle wrapped to (-pi, pi] (:func:`asvpilot.frames.wrap_pi`)."""
        w = math.fmod(a + _PI, _TWO_PI)
        if w <= 0.0:
            w += _TWO_PI
        return w - _PI

    @staticmethod
    def zeros_like(x: Any) -> Any:
        return 0.0


class NumpyNamespace:
    """``xp`` for (N,) arrays: numpy's ufuncs (``tanh`` replaceable, for the tests)."""

    __slots__ = ("tanh",)
    name = "numpy"
    cos = staticmethod(np.cos)
    sin = staticmethod(np.sin)
    sqrt = staticmethod(np.sqrt)
    abs = staticmethod(np.abs)
    atan2 = staticmethod(np.arctan2)

    def __init__(self, tanh: Any = np.tanh) -> None:
        self.tanh = tanh

    @staticmethod
    def where(cond: Any, a: Any, b: Any) -> Any:
        return np.where(cond, a, b)

    @staticmethod
    def clip(x: Any, lo: Any, hi: Any) -> Any:
        return np.where(x > hi, hi, np.where(x < lo, lo, x))

    @staticmethod
    def clip_all(xs: Any, los: Any, his: Any) -> list[Any]:
        return [
            np.where(x > hi, hi, np.where(x < lo, lo, x))
            for x, lo, hi in zip(xs, los, his, strict=True)
        ]

    @staticmethod
    def sign(x: Any) -> Any:
        return np.where(x > 0.0, 1.0, np.where(x < 0.0, -1.0, 0.0))

    @staticmethod
    def any3(a: Any, b: Any, c: Any) -> Any:
        return a | b | c

    @staticmethod
    def wrap_pi(a: Any) -> Any:
        w = np.fmod(a + _PI, _TWO_PI)
        return np.where(w <= 0.0, w + _TWO_PI, w) - _PI

    @staticmethod
    def zeros_like(x: Any) -> Any:
        return np.zeros_like(x)


Namespace = ScalarNamespace | NumpyNamespace
SCALAR = ScalarNamespace()
NUMPY = NumpyNamespace()
