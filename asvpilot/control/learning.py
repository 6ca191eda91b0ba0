"""The single-layer neural network of eq. (22) and its on-line learning laws.

``tau_nn = Y(xi) W`` (22): the regressor is the network's input layer and the weights W
approximate the parameter vector theta. The printed law (25)/(37) contains
``K_theta (theta - W)``, which needs the unknown theta and cannot be implemented
(paper-notes item 3). Implemented laws:

``paper38``
    ``W_dot = Gamma Y^T e_c`` (eq. (38), i.e. K_theta = 0). W can drift without persistent
    excitation.
``sigma``
    sigma-modification ``W_dot = Gamma (Y^T e_c - sigma W)``: keeps W bounded.
``e_modification``
    e-modification (Narendra & Annaswamy 1987) ``W_dot = Gamma (Y^T e_c - sigma_e ||e_c||
    (W - W_0))``: a leak towards the initial weights W_0 that scales with the tracking error,
    so it vanishes as e_c -> 0 (no bias at zero error, unlike sigma) and grows with the
    noise that reaches e_c. With the nominal feed-forwards (deviations items 26, 27) W_0 = 0
    *is* the nominal model: the leak pulls an unexcited direction back to it.
``projection``
    ``W_dot = Gamma Y^T e_c`` followed by projection of W onto a box ``[w_min, w_max]`` or a
    ball ``||W - center|| <= radius``.

Independently of the law, an optional **dead zone** ``d = (d_u, d_v, d_r)`` acts on the error
the law learns from (after the anti-windup): each component is soft-thresholded,
``e_i - clip(e_i, -d_i, d_i)`` (:meth:`NeuralNetwork.dead_zone_error`), so an axis inside its
zone contributes nothing to the update (W stands still while all three are inside) and one
outside contributes its excess over the threshold. This is the continuous dead zone (Slotine
& Li 1991, ch. 8) rather than the switched one (Peterson & Narendra 1982): the step is as
continuous in e_c as e_c itself, so noise near the threshold does not switch the whole
learning step on and off. ``||e_c||`` of e-modification is taken of the same error. The
threshold is in the units of e_c; to stop a noise-driven walk it must sit above e_c's noise
(behind the estimator on realism-circle-rtk: std 0.008 / 0.010 m/s, 0.0011 rad/s).

``type: nn`` learns with e-modification, ``sigma_e = 0.01`` (docs/deviations.md item 28);
``type: nn_as_specified`` with (38).

Beyond the nine weights of (22), the network may carry extra weights for extra regressor
columns (nonlinear damping, bias; :func:`asvpilot.control.regressor.extra_features`), each with
its own diagonal gain. Independently of the law, an optional **box** ``[lo, hi]`` (per weight,
infinite sides allowed) is applied after every update: the physically plausible box of the
controller's default (``m_ii >= 0``, ``d_ii >= 0``, every weight within a bound) is what
keeps W from drifting. ``normalised`` divides the step by ``1 + ||Y||^2`` (the caller passes
``||Y||^2``): the normalised-gradient law, robust to the sampling rate for large regressors.

Integration of W is **explicit (forward) Euler with the controller's step dt**:
``W_{k+1} = P(W_k + dt W_dot(W_k, Y_k, e_c,k))`` where P is the projection (identity for the
other laws). tau at step k uses W_k; the update happens after tau is computed.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import mul
from typing import Any, Literal

from asvpilot.control.xp import SCALAR, Namespace

Vec9 = tuple[float, ...]

__all__ = ["LEARNING_LAWS", "NeuralNetwork"]

LearningLaw = Literal["paper38", "sigma", "e_modification", "projection"]
#: Every learning law :class:`NeuralNetwork` implements.
LEARNING_LAWS: tuple[LearningLaw, ...] = ("paper38", "sigma", "e_modification", "projection")


class NeuralNetwork:
    """Weights W of eq. (22) with a learning law and an explicit Euler update.

    Parameters
    ----------
    gamma : 9 numbers (diagonal) or 9x9 matrix
        Gamma of (38), positive definite.
    w0 : 9 numbers
        Initial weights (zeros: nothing known about the vessel).
    law : "paper38", "sigma", "e_modification" or "projection"
    sigma : float
        sigma-modification gain (law "sigma").
    sigma_e : float
        e-modification gain (law "e_modification") [1 / (m/s)]: the leak rate per unit of
        ``||e_c||``.
    dead_zone : 3 numbers >= 0 or None
        Per-axis half-width of the dead zone on e_c (m/s, m/s, rad/s); None: no dead zone.
    w_min, w_max : 9 numbers
        Box for the projection law.
    center, radius : 9 numbers, float
        Ball for the projection law (used when ``radius`` is given).
    gamma_extra, w0_extra : numbers
        Diagonal gains and initial values of the extra weights (after the nine of (22)).
    lo, hi : numbers, one per weight (9 + extras)
        The box applied after every update, whatever the law (None: no box).
    normalised : bool
        Divide each step by ``1 + ||Y||^2``.
    """

    __slots__ = (
        "_diag",
        "_gain",
        "_gamma",
        "box_hi",
        "box_lo",
        "center",
        "dead_zone",
        "dz_on",
        "emod_on",
        "gamma_extra",
        "law",
        "learning",
        "n",
        "normalised",
        "proj_ball",
        "proj_box",
        "radius",
        "sigma",
        "sigma_e",
        "sigma_on",
        "w",
        "w0",
        "w_max",
        "w_min",
        "xp",
    )

    def __init__(
        self,
        *,
        gamma: Sequence[float] | Sequence[Sequence[float]],
        w0: Sequence[float] = (0.0,) * 9,
        law: LearningLaw = "paper38",
        sigma: float = 0.0,
        sigma_e: float = 0.0,
        dead_zone: Sequence[float] | None = None,
        w_min: Sequence[float] | None = None,
        w_max: Sequence[float] | None = None,
        center: Sequence[float] | None = None,
        radius: float | None = None,
        gamma_extra: Sequence[float] = (),
        w0_extra: Sequence[float] | None = None,
        lo: Sequence[float] | None = None,
        hi: Sequence[float] | None = None,
        normalised: bool = False,
        xp: Namespace = SCALAR,
    ) -> None:
        if len(w0) != 9:
            raise ValueError("w0 needs 9 values")
        rows = list(gamma)
        if len(rows) != 9:
            raise ValueError("Gamma needs 9 diagonal values or 9 rows of 9")
        if all(isinstance(g, int | float) for g in rows):
            diag = [float(g) for g in rows]  # type: ignore[arg-type]
            if not all(g >= 0 for g in diag):
                raise ValueError("Gamma's diagonal must be >= 0")
            self._diag: list[float] | None = diag
            self._gamma: list[list[float]] | None = None
        else:
            mat = [[float(x) for x in row] for row in rows]  # type: ignore[attr-defined]
            if any(len(row) != 9 for row in mat):
                raise ValueError("Gamma needs 9 rows of 9")
            if any(
                abs(mat[i][j] - mat[j][i]) > 1e-12 * (1 + abs(mat[i][j]))
                for i in range(9)
                for j in range(9)
            ):
                raise ValueError("Gamma must be symmetric")
            self._diag = None
            self._gamma = mat
        if law not in LEARNING_LAWS:
            raise ValueError(f"unknown learning law {law!r}")
        if law == "sigma" and not sigma > 0:
            raise ValueError("the sigma law needs sigma > 0")
        if law == "e_modification" and not sigma_e > 0:
            raise ValueError("the e_modification law needs sigma_e > 0")
        if dead_zone is not None and (len(dead_zone) != 3 or not all(d >= 0 for d in dead_zone)):
            raise ValueError("the dead zone needs 3 values >= 0")
        if law == "projection":
            if radius is None and (w_min is None or w_max is None):
                raise ValueError("the projection law needs w_min and w_max, or a radius")
            if radius is not None and not radius > 0:
                raise ValueError("projection radius must be > 0")
            if (
                w_min is not None
                and w_max is not None
                and any(lo > hi for lo, hi in zip(w_min, w_max, strict=True))
            ):
                raise ValueError("projection box needs w_min <= w_max")
        self.law: LearningLaw = law
        self.sigma = float(sigma)
        self.sigma_e = float(sigma_e)
        self.dead_zone = None if dead_zone is None else tuple(float(d) for d in dead_zone)
        self.dz_on = dead_zone is not None
        self.w_min = [float(x) for x in w_min] if w_min is not None else None
        self.w_max = [float(x) for x in w_max] if w_max is not None else None
        self.center = [float(x) for x in center] if center is not None else [0.0] * 9
        self.radius = radius
        self.gamma_extra = [float(g) for g in gamma_extra]
        if not all(g >= 0 for g in self.gamma_extra):
            raise ValueError("extra gains must be >= 0")
        n_extra = len(self.gamma_extra)
        self.n = 9 + n_extra
        ext = [0.0] * n_extra if w0_extra is None else [float(x) for x in w0_extra]
        if len(ext) != n_extra:
            raise ValueError(f"w0_extra needs {n_extra} values")
        self.w0 = [float(x) for x in w0] + ext
        if (lo is None) != (hi is None):
            raise ValueError("a box needs both lo and hi")
        if lo is not None and hi is not None:
            if len(lo) != self.n or len(hi) != self.n:
                raise ValueError(f"the box needs {self.n} values per side")
            if any(a > b for a, b in zip(lo, hi, strict=True)):
                raise ValueError("the box needs lo <= hi")
        self.box_lo = [float(x) for x in lo] if lo is not None else None
        self.box_hi = [float(x) for x in hi] if hi is not None else None
        self.normalised = bool(normalised)
        self.sigma_on = law == "sigma"
        self.emod_on = law == "e_modification"
        self._gain = None if self._diag is None else self._diag + self.gamma_extra
        self.proj_box = law == "projection" and self.w_min is not None
        self.proj_ball = law == "projection" and radius is not None
        self.xp: Namespace = xp
        self.learning = True
        self.w: list[Any] = self._project(list(self.w0))

    def reset(self) -> None:
        self.w = self._project(list(self.w0))

    def dead_zone_error(self, e: Sequence[Any]) -> tuple[Any, Any, Any]:
        """The error the law learns from, through the dead zone: ``e_i - clip(e_i, -d_i, d_i)``
        per axis (zero inside, the excess outside). A kernel (floats or (N,) arrays)."""
        d = self.dead_zone
        assert d is not None
        clip = self.xp.clip
        return (
            e[0] - clip(e[0], -d[0], d[0]),
            e[1] - clip(e[1], -d[1], d[1]),
            e[2] - clip(e[2], -d[2], d[2]),
        )

    def update(self, grad: Sequence[Any], dt: float, y_norm2: Any = 0.0, e_norm: Any = 0.0) -> None:
        """One explicit Euler step of the learning law; ``grad`` is ``Y^T e_c`` (n values).

        ``y_norm2`` is ``||Y||^2`` (Frobenius), used by the normalised law only; ``e_norm`` is
        ``||e_c||`` (of the error ``grad`` was formed with), used by e-modification only. A
        kernel: weights and gradient are floats or (N,) arrays, as ``xp`` is bound.
        """
        if not self.learning or dt <= 0.0:
            return
        w = self.w
        h: Any = dt / (1.0 + y_norm2) if self.normalised else dt
        if self.sigma_on:
            s = self.sigma
            grad = [gi - s * wi for gi, wi in zip(grad, w, strict=True)]
        elif self.emod_on:  # the leak sigma_e ||e_c|| (W - W_0)
            k = self.sigma_e * e_norm
            grad = [gi - k * (wi - ri) for gi, wi, ri in zip(grad, w, self.w0, strict=True)]
        gain = self._gain
        if gain is not None:  # diagonal Gamma (with the extra gains)
            new = [wi + h * ki * gi for wi, ki, gi in zip(w, gain, grad, strict=True)]
        else:
            mat = self._gamma
            assert mat is not None
            new = [w[i] + h * sum(map(mul, mat[i], grad[:9])) for i in range(9)]
            new += [w[9 + j] + h * gj * grad[9 + j] for j, gj in enumerate(self.gamma_extra)]
        self.w = self._project(new)

    def _project(self, w: list[Any]) -> list[Any]:
        """The box (if any), then the projection law's box and ball (kernel)."""
        if self.box_lo is not None and self.box_hi is not None:
            w = self.xp.clip_all(w, self.box_lo, self.box_hi)
        if self.proj_box:
            lo, hi = self.w_min, self.w_max
            assert lo is not None and hi is not None
            w = self.xp.clip_all(w[:9], lo, hi) + w[9:]
        if self.proj_ball:
            xp = self.xp
            c = self.center
            rad = self.radius
            assert rad is not None
            d2: Any = 0.0
            for i in range(9):
                d = w[i] - c[i]
                d2 += d * d
            out = d2 > rad * rad
            k = rad / xp.sqrt(xp.where(out, d2, rad * rad))
            w = [xp.where(out, c[i] + (w[i] - c[i]) * k, w[i]) for i in range(9)] + w[9:]
        return w
