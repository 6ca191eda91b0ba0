"""Controller configuration (named after the paper's symbols) and construction from it."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from asvpilot.config import Ctx, param, vector3
from asvpilot.control.base import Controller, Limits, Saturation
from asvpilot.control.kinematic import KinematicLaw
from asvpilot.control.learning import NeuralNetwork
from asvpilot.control.nn import NNController
from asvpilot.control.pid import PIDController, pole_placement_gains
from asvpilot.control.robust import RobustTerm
from asvpilot.control.smc import SMCController
from asvpilot.control.underactuated_factory import (
    LOSPIDConfig,
    UnderactuatedNNConfig,
    build_underactuated,
)
from asvpilot.model import ModelConfig, build_params

Vec3 = tuple[float, float, float]
V3 = "number or list of 3 numbers"

__all__ = [
    "AS_SPECIFIED",
    "ControllerConfig",
    "NNAsSpecifiedConfig",
    "NNConfig",
    "PIDConfig",
    "SMCConfig",
    "build_controller",
    "extra_layout",
    "format_resolved",
    "physical_box",
    "resolve_controller",
    "resolved_json",
]


def _positive3(value: Any, ctx: Ctx) -> Vec3:
    v = vector3(value, ctx)
    for i, x in enumerate(v):
        if not x > 0:
            ctx.child(i).fail("a number > 0", x)
    return v


def _nonneg3(value: Any, ctx: Ctx) -> Vec3:
    v = vector3(value, ctx)
    for i, x in enumerate(v):
        if not x >= 0:
            ctx.child(i).fail("a number >= 0", x)
    return v


def _any3(value: Any, ctx: Ctx) -> Vec3:
    return vector3(value, ctx)


def _optional_positive3(value: Any, ctx: Ctx) -> Vec3 | None:
    return None if value is None else _positive3(value, ctx)


def _gamma(value: Any, ctx: Ctx) -> tuple[float, ...] | tuple[tuple[float, ...], ...]:
    """Gamma of (38): a number (times I_9), 9 diagonal values, or a symmetric 9x9 matrix."""

    def num(x: Any, c: Ctx) -> float:
        if isinstance(x, bool) or not isinstance(x, int | float) or not math.isfinite(x):
            c.fail("a finite number", x)
        return float(x)

    if isinstance(value, int | float) and not isinstance(value, bool):
        g = num(value, ctx)
        if g < 0:
            ctx.fail("a number >= 0", value)
        return (g,) * 9
    if isinstance(value, list) and len(value) == 9:
        if all(not isinstance(x, list) for x in value):
            diag = tuple(num(x, ctx.child(i)) for i, x in enumerate(value))
            for i, x in enumerate(diag):
                if x < 0:
                    ctx.child(i).fail("a number >= 0", x)
            return diag
        rows = []
        for i, row in enumerate(value):
            if not isinstance(row, list) or len(row) != 9:
                ctx.child(i).fail("a row of 9 numbers", row)
            rows.append(tuple(num(x, ctx.child(i).child(j)) for j, x in enumerate(row)))
        for i in range(9):
            for j in range(i):
                if abs(rows[i][j] - rows[j][i]) > 1e-12 * (1.0 + abs(rows[i][j])):
                    ctx.fail("a symmetric 9x9 matrix", f"Gamma[{i}][{j}] != Gamma[{j}][{i}]")
        return tuple(rows)
    ctx.fail("a number, 9 diagonal values, or a 9x9 matrix", value)


@dataclass(frozen=True, kw_only=True)
class ProjectionConfig:
    """Where the projection learning law keeps W: a box, a ball, or both."""

    w_min: tuple[float, ...] | None = param(None, doc="lower corner of the box (9 values)")
    w_max: tuple[float, ...] | None = param(None, doc="upper corner of the box (9 values)")
    center: tuple[float, ...] | None = param(None, doc="centre of the ball (9 values; default 0)")
    radius: float | None = param(None, gt=0.0, doc="radius of the ball")

    def __post_init__(self) -> None:
        for key in ("w_min", "w_max", "center"):
            val = getattr(self, key)
            if val is not None and len(val) != 9:
                raise ValueError(f"projection.{key} needs 9 values, got {len(val)}")
        if (self.w_min is None) != (self.w_max is None):
            raise ValueError("projection needs both w_min and w_max for a box")
        if self.w_min is None and self.radius is None:
            raise ValueError("projection needs a box (w_min, w_max) or a ball (radius)")
        if (
            self.w_min is not None
            and self.w_max is not None
            and any(lo > hi for lo, hi in zip(self.w_min, self.w_max, strict=True))
        ):
            raise ValueError("projection box needs w_min <= w_max")


#: The values of ``type: nn_as_specified`` that differ from ``type: nn`` (the controller as
#: first specified, before issue 13's defaults; docs/deviations.md item 22).
AS_SPECIFIED: dict[str, Any] = {
    "command_shaping": "saturate",
    "regressor_damping": "linear",
    "regressor_bias": "none",
    "box": "none",
    "K_d": (0.5, 0.5, 0.5),
    "eps": 0.05,
    "discrete_limit": 0.0,
    "inertia_feedforward": False,
    "damping_feedforward": False,
    "learning_law": "paper38",
}


@dataclass(frozen=True, kw_only=True)
class NNConfig:
    """The paper's NN controller (21) with its pieces."""

    type: Literal["nn"] = param(doc="controller kind")
    name: str = param("nn", doc="label used for output files and tables")
    # every default below has one meaning, whatever else an entry gives; the controller as
    # first specified is its own type (NNAsSpecifiedConfig)
    k: Vec3 = param(
        (3.0, 3.0, 0.3),
        parse=_positive3,
        type_doc=V3 + ", each > 0",
        doc="k1, k2, k3 of the kinematic law (13)",
        unit="1/s",
    )
    nu_max: Vec3 | None = param(
        (1.0, 0.5, 0.4),
        parse=_optional_positive3,
        type_doc=V3 + " (each > 0) or null",
        doc="bound of the tanh-bounded kinematic law (the service's default controller and "
        "every realistic preset's NN have always had this one); null = unbounded (paper)",
        unit="m/s, m/s, rad/s",
    )
    command_shaping: Literal["feedback", "saturate"] = param(
        "feedback",
        doc="with nu_max: bound only the feedback part (no bias at zero error) or the whole "
        "command nu_max tanh(raw / nu_max) (the issue's original definition)",
    )
    nu_c_dot: Literal["exact", "numeric"] = param(
        "exact", doc="nu_c_dot by the chain rule through (6), (13), or by backward difference"
    )
    K_c: Vec3 = param(
        (8.0, 8.0, 8.0),
        parse=_positive3,
        type_doc=V3 + ", each > 0",
        doc="diagonal feedback gain of (21)",
    )
    Gamma: tuple[Any, ...] = param(
        (1.0,) * 9,
        parse=_gamma,
        type_doc="number, list of 9 numbers (diagonal) or 9x9 symmetric matrix",
        doc="learning gain of (38): number (x I_9), 9 diagonal values or 9x9",
    )
    learning_law: Literal["paper38", "sigma", "e_modification", "projection"] = param(
        "e_modification",
        doc="paper38: W_dot = Gamma Y^T e_c (38); sigma: minus sigma W; e_modification: minus "
        "sigma_e ||e_c|| (W - w0), the default (docs/deviations.md item 28); projection: "
        "box/ball",
    )
    sigma: float = param(0.0, ge=0.0, doc="sigma-modification gain (learning_law: sigma)")
    sigma_e: float = param(
        0.01,
        ge=0.0,
        doc="e-modification gain (learning_law: e_modification): the leak towards w0 per unit "
        "of ||e_c||",
        unit="s/m",
    )
    dead_zone: Vec3 = param(
        (0.0, 0.0, 0.0),
        parse=_nonneg3,
        type_doc=V3 + ", each >= 0",
        doc="per-axis half-width of the dead zone on the error the law learns from: each "
        "component of e_c soft-thresholded, e - clip(e, -d, d) (no learning inside); 0 = none",
        unit="m/s, m/s, rad/s",
    )
    projection: ProjectionConfig | None = param(None, doc="box/ball for learning_law: projection")
    w0: tuple[float, ...] = param((0.0,) * 9, doc="initial NN weights W(0), 9 values")
    learning: bool = param(True, doc="false freezes W at w0 (the 'Gamma = 0' comparison)")
    robust: Literal["paper", "sign", "tanh"] = param("tanh", doc="form of the robust term (26)")
    K_d: Vec3 = param(
        (1.5, 1.5, 1.5),
        parse=_any3,
        type_doc=V3,
        doc="k_d (paper: constant vector) or K_d (sign, tanh) of (26)",
        unit="N, N, N m",
    )
    eps: float = param(
        0.01, gt=0.0, doc="boundary layer of the tanh robust term", unit="m/s, rad/s"
    )
    discrete_limit: float = param(
        1.0,
        ge=0.0,
        lt=2.0,
        doc="rho of the discrete stability limit: the tanh robust term's in-layer slope "
        "K_d / eps is capped per step so that (K_c + 1 + K_d / eps) dt / m + k dt <= rho per "
        "axis, with m = inertia_min (docs/deviations.md item 23); 0 = no cap",
    )
    inertia_min: Vec3 = param(
        (25.8, 33.8, 2.76),
        parse=_positive3,
        type_doc=V3 + ", each > 0",
        doc="a lower bound of the vessel's inertia m11, m22, m33 (with added mass), used by "
        "the discrete limit and the inertia feed-forward (default: Cybership II)",
        unit="kg, kg, kg m^2",
    )
    inertia_feedforward: bool = param(
        True,
        doc="add the nominal inertia inertia_min times the reference's part of nu_c_dot (and "
        "its Coriolis terms) to (21), Y(nu, nu_c, nu_ff_dot) theta_0: W learns the rest "
        "(docs/deviations.md item 26)",
    )
    damping_feedforward: bool = param(
        True,
        doc="add the nominal damping of damping_nominal at the reference's part of nu_c, "
        "D_0(nu_ff) nu_ff, to (21): W learns the rest (docs/deviations.md item 27)",
    )
    damping_nominal: ModelConfig = param(
        default_factory=ModelConfig,
        doc="the nominal model whose damping the damping feed-forward uses (its inertia is "
        "not used: that is inertia_min)",
    )
    anti_windup: Literal["freeze", "auxiliary", "off"] = param(
        "freeze",
        doc="freeze: no learning on an axis whose force was clipped; auxiliary: learn from e_c "
        "minus a state driven by the clipped part of tau; off: learn from the full e_c",
    )
    aux_mass_min: float = param(
        1.0, gt=0.0, doc="floor of W's mass estimates in the auxiliary anti-windup state"
    )
    regressor_damping: Literal["linear", "nonlinear"] = param(
        "nonlinear",
        doc="linear: (18) only; nonlinear: add |u| u_c, u^2 u_c, |v| v_c, |r| v_c, |v| r_c, "
        "|r| r_c columns (Skjetne-type damping)",
    )
    regressor_bias: Literal["none", "body", "earth"] = param(
        "earth",
        doc="none; body: a constant body-frame force per axis; earth: body plus cos/sin(psi) "
        "per axis (an earth-fixed force such as a current's drag)",
    )
    Gamma_damping: float = param(1.0, ge=0.0, doc="learning gain of the nonlinear damping weights")
    Gamma_bias: float = param(3.0, ge=0.0, doc="learning gain of the bias weights")
    box: Literal["physical", "none"] = param(
        "physical",
        doc="physical: after every update keep m11, m22, m33, d11, d22, d33 (and the nonlinear "
        "diagonal damping) >= 0 and every weight within +/- box_bound; none: no box",
    )
    box_bound: float = param(1000.0, gt=0.0, doc="bound on |W_i| of the physical box")
    normalised: bool = param(
        False, doc="normalised gradient: divide the learning step by 1 + ||Y||^2"
    )

    def __post_init__(self) -> None:
        if len(self.w0) != 9:
            raise ValueError(f"w0 needs 9 values, got {len(self.w0)}")
        if self.learning_law == "sigma" and not self.sigma > 0:
            raise ValueError("learning_law 'sigma' needs sigma > 0")
        if self.learning_law == "e_modification" and not self.sigma_e > 0:
            raise ValueError("learning_law 'e_modification' needs sigma_e > 0")
        if self.learning_law == "projection" and self.projection is None:
            raise ValueError("learning_law 'projection' needs a 'projection' box or ball")
        if self.robust != "paper" and any(k < 0 for k in self.K_d):
            raise ValueError("K_d must be >= 0 for the sign and tanh robust terms")


@dataclass(frozen=True, kw_only=True)
class NNAsSpecifiedConfig(NNConfig):
    """The NN controller as first specified: ``type: nn`` with the defaults it had before
    issue 13 (whole-command tanh bound, paper regressor (18) only, no bias, no box,
    K_d 0.5, eps 0.05, the paper's learning law (38)). The presets that compare with the
    paper and the independent reference use it; every key keeps its meaning (deviations.md
    items 22, 28)."""

    type: Literal["nn_as_specified"] = param(doc="controller kind")  # type: ignore[assignment]
    name: str = param("nn_as_specified", doc="label used for output files and tables")
    command_shaping: Literal["feedback", "saturate"] = param(
        "saturate",
        doc="with nu_max: bound only the feedback part (no bias at zero error) or the whole "
        "command nu_max tanh(raw / nu_max) (the issue's original definition)",
    )
    K_d: Vec3 = param(
        (0.5, 0.5, 0.5),
        parse=_any3,
        type_doc=V3,
        doc="k_d (paper: constant vector) or K_d (sign, tanh) of (26)",
        unit="N, N, N m",
    )
    eps: float = param(
        0.05, gt=0.0, doc="boundary layer of the tanh robust term", unit="m/s, rad/s"
    )
    regressor_damping: Literal["linear", "nonlinear"] = param(
        "linear",
        doc="linear: (18) only; nonlinear: add |u| u_c, u^2 u_c, |v| v_c, |r| v_c, |v| r_c, "
        "|r| r_c columns (Skjetne-type damping)",
    )
    regressor_bias: Literal["none", "body", "earth"] = param(
        "none",
        doc="none; body: a constant body-frame force per axis; earth: body plus cos/sin(psi) "
        "per axis (an earth-fixed force such as a current's drag)",
    )
    box: Literal["physical", "none"] = param(
        "none",
        doc="physical: after every update keep m11, m22, m33, d11, d22, d33 (and the nonlinear "
        "diagonal damping) >= 0 and every weight within +/- box_bound; none: no box",
    )
    discrete_limit: float = param(
        0.0,
        ge=0.0,
        lt=2.0,
        doc="rho of the discrete stability limit of the robust term's in-layer slope "
        "(docs/deviations.md item 23); 0 = no cap (the fixed layer, as first specified)",
    )
    inertia_feedforward: bool = param(
        False,
        doc="add the nominal inertia feed-forward (docs/deviations.md item 26); false as first "
        "specified",
    )
    damping_feedforward: bool = param(
        False,
        doc="add the nominal damping feed-forward (docs/deviations.md item 27); false as first "
        "specified",
    )
    learning_law: Literal["paper38", "sigma", "e_modification", "projection"] = param(
        "paper38",
        doc="paper38: W_dot = Gamma Y^T e_c (38), as first specified; sigma: minus sigma W; "
        "e_modification: minus sigma_e ||e_c|| (W - w0) (docs/deviations.md item 28); "
        "projection: box/ball",
    )


@dataclass(frozen=True, kw_only=True)
class PIDConfig:
    """Earth-frame PID (39) rotated into the body frame."""

    type: Literal["pid"] = param(doc="controller kind")
    name: str = param("pid", doc="label used for output files and tables")
    K_P: Vec3 = param(
        (1.0, 1.0, 0.5),
        parse=_nonneg3,
        type_doc=V3 + ", each >= 0",
        doc="proportional gain of (39)",
    )
    K_D: Vec3 = param(
        (6.0, 6.0, 1.0), parse=_nonneg3, type_doc=V3 + ", each >= 0", doc="derivative gain of (39)"
    )
    K_I: Vec3 = param(
        (0.05, 0.04, 0.05), parse=_nonneg3, type_doc=V3 + ", each >= 0", doc="integral gain of (39)"
    )
    anti_windup: bool = param(True, doc="hold the integral in steps where an axis saturates")
    tuning: Literal["gains", "pole_placement"] = param(
        "gains",
        doc="gains: K_P, K_D, K_I as given; pole_placement: computed from 'nominal' and "
        "'bandwidth' (triple pole at -bandwidth per axis), K_P, K_D, K_I ignored",
    )
    bandwidth: Vec3 = param(
        (0.5, 0.5, 0.5),
        parse=_positive3,
        type_doc=V3 + ", each > 0",
        doc="closed-loop pole of the pole-placement tuning",
        unit="rad/s",
    )
    nominal: ModelConfig = param(
        default_factory=ModelConfig, doc="the nominal model the pole placement uses"
    )


@dataclass(frozen=True, kw_only=True)
class SMCConfig:
    """Sliding-mode controller (40) on a nominal model."""

    type: Literal["smc"] = param(doc="controller kind")
    name: str = param("smc", doc="label used for output files and tables")
    L: Vec3 = param((1.0, 5.0, 5.0), parse=_positive3, type_doc=V3 + ", each > 0", doc="L of (40)")
    K: Vec3 = param(
        (0.1, 0.1, 0.1), parse=_nonneg3, type_doc=V3 + ", each >= 0", doc="switching gain K of (40)"
    )
    Lambda: Vec3 = param(
        (1.0, 1.0, 1.0),
        parse=_positive3,
        type_doc=V3 + ", each > 0",
        doc="Lambda of the sliding surface",
    )
    boundary_layer: float = param(0.0, ge=0.0, doc="0: sgn(s); > 0: tanh(s / boundary_layer)")
    nominal: ModelConfig = param(
        default_factory=ModelConfig, doc="the nominal model the SMC believes in"
    )


ControllerConfig = (
    NNConfig | NNAsSpecifiedConfig | PIDConfig | SMCConfig | UnderactuatedNNConfig | LOSPIDConfig
)


def resolve_controller(cfg: ControllerConfig) -> list[tuple[str, Any, str]]:
    """Every key of a controller entry with its value and where it came from.

    Rows ``(key, value, source)``, source ``"file"`` (the entry gave the key), ``"default"``
    (it did not: the type's default), or ``"code"`` (built in code, not loaded from a file).
    Nested entries (``projection``, ``nominal``) are flattened to dotted keys.
    """
    from asvpilot.config import given_keys

    rows: list[tuple[str, Any, str]] = []

    def walk(obj: Any, prefix: str, inherited: str | None) -> None:
        given = given_keys(obj)
        for f in dataclasses.fields(obj):
            value = getattr(obj, f.name)
            if inherited == "default":
                src = "default"
            elif given is None:
                src = "code"
            else:
                src = "file" if f.name in given else "default"
            if dataclasses.is_dataclass(value) and not isinstance(value, type):
                walk(value, f"{prefix}{f.name}.", src if src == "default" else None)
            else:
                rows.append((f"{prefix}{f.name}", value, src))

    walk(cfg, "", None)
    return rows


def resolved_json(cfg: ControllerConfig) -> dict[str, Any]:
    """:func:`resolve_controller` as JSON-ready ``{key: {"value": ..., "source": ...}}``."""

    def plain(v: Any) -> Any:
        if isinstance(v, tuple | list):
            return [plain(x) for x in v]
        if isinstance(v, dict):
            return {str(k): plain(x) for k, x in v.items()}
        if v is None or isinstance(v, bool | int | float | str):
            return v
        return repr(v)

    return {k: {"value": plain(v), "source": src} for k, v, src in resolve_controller(cfg)}


def format_resolved(cfg: ControllerConfig) -> str:
    """:func:`resolve_controller` as lines ``key = value  (source)``."""
    return "\n".join(f"  {k} = {v!r}  ({src})" for k, v, src in resolve_controller(cfg))


_THETA_NONNEG = (True, True, False, True, True, True, False, False, True)
# Per row, (is a damping weight, must be >= 0) of the nonlinear damping columns, in the
# order of asvpilot.control.regressor.extra_features.
_DAMPING_ROWS = (
    (True, True),  # |u| u_c, u^2 u_c: d11's speed terms
    (True, True, False, False),  # |v| v_c, |r| v_c (d22), |v| r_c, |r| r_c (d23)
    (False, False, False, True),  # d32's terms, d33's |v| (negative for Skjetne), d33's |r|
)


def extra_layout(cfg: NNConfig) -> list[tuple[str, bool]]:
    """(kind, must be >= 0) of every extra weight of ``cfg``, in the network's order."""
    n_bias = {"none": 0, "body": 1, "earth": 3}[cfg.regressor_bias]
    out: list[tuple[str, bool]] = []
    for row in _DAMPING_ROWS:
        if cfg.regressor_damping == "nonlinear":
            out += [("damping", nn) for nn in row]
        out += [("bias", False)] * n_bias
    return out


def physical_box(
    cfg: NNConfig, saturation: Limits | None = None
) -> tuple[list[float], list[float]]:
    """The ``box: physical`` bounds for the weights of ``cfg`` (9 + extras).

    Inertia and damping weights: the diagonal ones >= 0, all within ``+/- box_bound``. Bias
    weights: within the axis's actuator authority ``max(|tau_min|, |tau_max|)`` (a bias the
    actuators could not cancel is not a plausible estimate), ``box_bound`` without limits.
    """
    b = cfg.box_bound
    lo = [0.0 if nn else -b for nn in _THETA_NONNEG]
    hi = [b] * 9
    sat = saturation or Saturation()
    n_bias = {"none": 0, "body": 1, "earth": 3}[cfg.regressor_bias]
    layout = iter(extra_layout(cfg))
    for axis in range(3):
        auth = min(b, max(abs(sat.tau_min[axis]), abs(sat.tau_max[axis])))
        n_damp = len(_DAMPING_ROWS[axis]) if cfg.regressor_damping == "nonlinear" else 0
        for _ in range(n_damp):
            _, nonneg = next(layout)
            lo.append(0.0 if nonneg else -b)
            hi.append(b)
        for _ in range(n_bias):
            next(layout)
            lo.append(-auth)
            hi.append(auth)
    return lo, hi


def _damping_coefficients(cfg: NNConfig) -> Any:
    """The ``(c0, c_u, c_uu, c_v, c_r)`` of d11, d22, d23, d32, d33 of ``damping_nominal``."""
    p = build_params(cfg.damping_nominal)
    return tuple((t.c0, t.c_u, t.c_uu, t.c_v, t.c_r) for t in (p.d11, p.d22, p.d23, p.d32, p.d33))


def build_controller(cfg: ControllerConfig, saturation: Limits | None = None) -> Controller:
    """Instantiate the controller a config describes."""
    if isinstance(cfg, UnderactuatedNNConfig | LOSPIDConfig):
        return build_underactuated(cfg, saturation)
    if isinstance(cfg, NNConfig):
        proj = cfg.projection
        gamma: Any = cfg.Gamma
        lo, hi = physical_box(cfg, saturation) if cfg.box == "physical" else (None, None)
        extra = [
            cfg.Gamma_damping if kind == "damping" else cfg.Gamma_bias
            for kind, _ in extra_layout(cfg)
        ]
        net = NeuralNetwork(
            gamma=gamma,
            w0=cfg.w0,
            law=cfg.learning_law,
            sigma=cfg.sigma,
            sigma_e=cfg.sigma_e,
            dead_zone=cfg.dead_zone if any(d > 0 for d in cfg.dead_zone) else None,
            w_min=proj.w_min if proj else None,
            w_max=proj.w_max if proj else None,
            center=proj.center if proj else None,
            radius=proj.radius if proj else None,
            gamma_extra=extra,
            lo=lo,
            hi=hi,
            normalised=cfg.normalised,
        )
        net.learning = cfg.learning
        return NNController(
            kinematic=KinematicLaw(
                cfg.k, nu_max=cfg.nu_max, nu_c_dot=cfg.nu_c_dot, shaping=cfg.command_shaping
            ),
            network=net,
            robust=RobustTerm(
                mode=cfg.robust,
                k_d=cfg.K_d,
                eps=cfg.eps,
                inertia=cfg.inertia_min if cfg.discrete_limit > 0 else None,
                rho=cfg.discrete_limit or 1.0,
                k=cfg.k,
                K_c=cfg.K_c,
            ),
            K_c=cfg.K_c,
            saturation=saturation,
            anti_windup=cfg.anti_windup,
            damping_terms=cfg.regressor_damping == "nonlinear",
            bias=cfg.regressor_bias,
            aux_mass_min=cfg.aux_mass_min,
            inertia_ff=cfg.inertia_min if cfg.inertia_feedforward else None,
            damping_ff=_damping_coefficients(cfg) if cfg.damping_feedforward else None,
            name=cfg.name,
        )
    if isinstance(cfg, PIDConfig):
        gains = (cfg.K_P, cfg.K_D, cfg.K_I)
        if cfg.tuning == "pole_placement":
            gains = pole_placement_gains(build_params(cfg.nominal), cfg.bandwidth)
        return PIDController(
            K_P=gains[0],
            K_D=gains[1],
            K_I=gains[2],
            saturation=saturation,
            anti_windup=cfg.anti_windup,
            name=cfg.name,
        )
    return SMCController(
        nominal=build_params(cfg.nominal),
        L=cfg.L,
        K=cfg.K,
        Lambda=cfg.Lambda,
        boundary_layer=cfg.boundary_layer,
        saturation=saturation,
        name=cfg.name,
    )
