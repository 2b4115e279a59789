"""Convergence study and consistency ratios of the discrete operators.

Refinement is l0 -> 0 at fixed re/l0 on the fixed box [0, 3]^dim: the particle count grows, the
manufactured field stays fixed in physical space. Errors are measured on interior particles only
(farther than re + 2 l0 from every face), so that no kernel support is truncated.

On a regular lattice every odd lattice moment vanishes, so an operator whose lattice sums are
consistent (consistency ratio 1 on the polynomial fields) has the O(re^2) Taylor remainder as its
leading error; re is proportional to l0 at fixed re/l0, hence order 2. An operator whose ratio
is not 1 keeps a relative error of about |ratio - 1| at every resolution (order 0). On perturbed
lattices at fixed re/l0 the standard operators do not converge at all; their order and error level
are recorded as a signature. An operator exact for linear fields on any distribution (the
difference gradient with the gradient correction of Khayyer & Gotoh 2011) has the O(re) quadratic
remainder of an asymmetric stencil as its leading error there: order 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import xarray as xr

from mpsval.kernels import compiled as fk
from mpsval.vv import distributions as dist
from mpsval.vv.manufactured import VectorField
from mpsval.vv.operators import (
    OPERATORS,
    Operator,
    Stencil,
    consistency_ratio,
    relative_errors,
)

#: kernel radii of the study (Koshizuka & Oka 1996 use 2.1 and 4.0 in 2-D; 3.1 in between)
RE_OVER_L0 = (2.1, 3.1, 4.0)
#: interior particles lie farther than re + EDGE_MARGIN_OVER_L0 * l0 from the box, so that no kernel
#: support is truncated
EDGE_MARGIN_OVER_L0 = 2.0
#: the observed order is the least-squares slope over this many finest levels
FIT_LEVELS = 3
#: relative errors below this are round-off of sums of O(100) double terms (~1e-15 each):
#: a slope fitted through them would be noise, so no order is reported
ROUND_OFF = 1e-12
#: a consistency ratio within this of 1 (and a residual below it) counts as exact: lattice sums
#: agree to ~1e-14, while the smallest inconsistency measured is ~5e-3 (Dn/Dt, 3-D, re = 4 l0)
EXACT_RATIO = 1e-10

#: accepted observed orders: a band around the order 2 that a lattice-consistent operator has (RULES,
#: "consistent"), and a lower bound for a variant added for a consistency ratio other than 1
CONSISTENT_ORDER = (1.9, 2.1)
CORRECTED_MIN_ORDER = 1.0
#: a tenth below 1: the slope through three levels, each one random draw of the jitter, scatters
FIRST_ORDER_MIN_ORDER = 0.9
RULES = {
    "consistent": "regular lattice: odd lattice moments vanish, so a lattice-consistent gradient or Laplacian "
                  "has an O(re^2) = O(l0^2) leading error at fixed re/l0: order 2, accept 1.9-2.1",
    "corrected": "variant added for a consistency ratio other than 1: at least order 1 (it must converge; a lower "
                 "bound, not a band)",
    "signature": "perturbed lattice at fixed re/l0: the operators are known not to converge; order and error "
                 "level are a recorded signature, not a gate",
    "first-order": "perturbed lattice, operator exact for linear fields on any distribution (the gradient "
                   "correction of Khayyer & Gotoh 2011): the O(re) = O(l0) quadratic remainder of an asymmetric "
                   "stencil leads: order 1, accept >= 0.9",
    "recorded": "the paper's SBV viscous term (Eq. 18) or Dn/Dt (Eq. 25) as printed, not gated; expected order 2 "
                "if the lattice consistency ratio is 1, else 0 (error plateau at |ratio - 1|)",
    "exact": "number density on the regular lattice equals n0 exactly; nothing to converge",
    "identity": "an identity between two discrete operators (the space-potential term, or the virtual surface "
                "particles' matrix completion, against the atmosphere's particles it stands for): exact on the "
                "regular lattice; nothing to converge",
}

#: order_check flag values
NOT_GATED, MISS, PASS = -1, 0, 1


def order_rule(op: Operator, jitter: float) -> tuple[str, float, float]:
    """(rule key, lowest, highest accepted order) for an operator on a distribution."""
    if jitter > 0.0 and op.linear_exact:
        return "first-order", FIRST_ORDER_MIN_ORDER, math.inf
    if jitter != 0.0:  # perturbed (jitter > 0) or relaxed (NaN): no convergence is expected
        return "signature", math.nan, math.nan
    if op.family == "number_density":
        return "exact", math.nan, math.nan
    if op.family == "identity":
        return "identity", math.nan, math.nan
    if op.family in ("gradient", "laplacian"):
        return "consistent", *CONSISTENT_ORDER
    if not op.paper:
        return "corrected", CORRECTED_MIN_ORDER, math.inf
    return "recorded", math.nan, math.nan


def observed_order(l0: np.ndarray, errors: np.ndarray, levels: int = FIT_LEVELS) -> float:
    """Least-squares slope of log(error) against log(l0) over the ``levels`` finest levels."""
    l0, errors = np.asarray(l0)[-levels:], np.asarray(errors)[-levels:]
    if not np.all(np.isfinite(errors)) or np.any(errors <= ROUND_OFF):
        return math.nan
    return float(np.polyfit(np.log(l0), np.log(errors), 1)[0])


def _fields(dim: int, factories) -> dict:
    """One instance per field factory: sympy compiles each expression once per dimension."""
    return {factory: factory(dim) for factory in factories}


def _rows(op: Operator, stencil: Stencil, inside: np.ndarray) -> np.ndarray:
    """The interior particles where the operator is defined."""
    return inside if op.rows is None else inside & op.rows(stencil)


def consistency(dims=(2, 3), re_over_l0=RE_OVER_L0) -> xr.Dataset:
    """discrete / exact on the polynomial fields of every operator, on interior particles of a
    regular lattice, with the residual that no scalar factor explains: once with exact positions
    (l0 = 1) and once in the unit box (l0 = 1/N, positions rounded), where neighbours at exactly
    r = re enter by round-off."""
    checks = [(op, factory) for op in OPERATORS for factory in op.consistency_fields]
    shape = (2, len(dims), len(checks), len(re_over_l0))
    ratio, residual = np.full(shape, np.nan), np.full(shape, np.nan)
    for d, dim in enumerate(dims):
        fields = _fields(dim, {f for _, f in checks})
        for r, re_l0 in enumerate(re_over_l0):
            margin = re_l0 + EDGE_MARGIN_OVER_L0
            per_side = 2 * math.ceil(margin) + 3
            for e, length in enumerate((float(per_side), 1.0)):
                l0 = length / per_side
                pos = dist.lattice(dim, per_side, length)
                stencil = Stencil.build(pos, fk.neighbours(pos, re_l0 * l0), re_l0, l0)
                inside = dist.interior(pos, length, margin * l0)
                for c, (op, factory) in enumerate(checks):
                    field = fields[factory]
                    rows = _rows(op, stencil, inside)
                    ratio[e, d, c, r], residual[e, d, c, r] = consistency_ratio(
                        op.discrete(stencil, field)[rows], op.exact(stencil, field)[rows])
    names = [f"{op.name}:{factory(2).name}" for op, factory in checks]
    dims3 = ("space_dim", "consistency_check", "re_over_l0")
    return xr.Dataset(
        {
            "consistency_ratio": (dims3, ratio[0], {
                "long_name": "least-squares factor c in discrete = c exact on a polynomial field, regular lattice",
                "units": "1"}),
            "consistency_residual": (dims3, residual[0], {
                "long_name": "|discrete - c exact| / |exact|: the part no scalar factor explains", "units": "1"}),
            "rounded_consistency_ratio": (dims3, ratio[1], {
                "long_name": "consistency_ratio on a lattice whose spacing is not a binary fraction "
                             "(neighbours at exactly r = re enter by round-off)", "units": "1"}),
            "rounded_consistency_residual": (dims3, residual[1], {
                "long_name": "consistency_residual on that lattice", "units": "1"}),
            "check_operator": ("consistency_check", [op.name for op, _ in checks]),
            "check_field": ("consistency_check", [f(2).name for _, f in checks]),
        },
        coords={"space_dim": list(dims), "consistency_check": names, "re_over_l0": list(re_over_l0)},
    )


@dataclass(frozen=True)
class Levels:
    """Resolutions of the study: particles per side of the box, coarse to fine, per dim."""

    per_side: dict[int, tuple[int, ...]]

    def __post_init__(self):
        counts = {len(v) for v in self.per_side.values()}
        if len(counts) != 1 or counts.pop() < FIT_LEVELS + 1:
            raise ValueError(f"every dimension needs the same number (>= {FIT_LEVELS + 1}) of levels")


def convergence(levels: Levels, re_over_l0=RE_OVER_L0, distributions: tuple[dist.Distribution, ...] | None = None,
                log: Callable[[str], None] = lambda _: None) -> xr.Dataset:
    """Relative L2 and L-infinity errors of every operator on every distribution (default: all of
    :func:`mpsval.vv.distributions.distributions`), re/l0 and level; :func:`assess` adds the orders."""
    dims = sorted(levels.per_side)
    nlevel = len(levels.per_side[dims[0]])
    distributions = distributions or dist.distributions()
    shape = (len(dims), len(OPERATORS), len(distributions), len(re_over_l0), nlevel)
    error_l2, error_linf = np.full(shape, np.nan), np.full(shape, np.nan)
    interior_count = np.zeros((len(dims), len(distributions), len(re_over_l0), nlevel), dtype=np.int64)
    l0 = np.array([[dist.BOX / n for n in levels.per_side[dim]] for dim in dims])
    for d, dim in enumerate(dims):
        fields = _fields(dim, {op.smooth_field for op in OPERATORS})
        for g, distribution in enumerate(distributions):
            for k, per_side in enumerate(levels.per_side[dim]):
                pos = distribution.positions(dim, per_side)
                # one list at the largest radius serves every re: operators cut at their own re
                nbrs = fk.neighbours(pos, max(re_over_l0) * l0[d, k])
                log(f"{dim}-D {distribution.name:>15} N = {per_side:>4}^{dim}: {nbrs.nnz / len(pos):.0f} neighbours")
                for r, re_l0 in enumerate(re_over_l0):
                    stencil = Stencil.build(pos, nbrs, re_l0, l0[d, k])
                    inside = dist.interior(pos, dist.BOX, (re_l0 + EDGE_MARGIN_OVER_L0) * l0[d, k])
                    if not inside.any():
                        raise ValueError(f"{dim}-D, N = {per_side}: no particle lies farther than re + "
                                         f"{EDGE_MARGIN_OVER_L0:g} l0 from the box at re/l0 = {re_l0:g}")
                    interior_count[d, g, r, k] = inside.sum()
                    for o, op in enumerate(OPERATORS):
                        field = fields[op.smooth_field]
                        rows = _rows(op, stencil, inside)
                        error_l2[d, o, g, r, k], error_linf[d, o, g, r, k] = relative_errors(
                            op.discrete(stencil, field)[rows], op.exact(stencil, field)[rows])
    ds = xr.Dataset(
        {
            "error_l2": (("space_dim", "operator", "distribution", "re_over_l0", "level"), error_l2, {
                "long_name": "relative L2 error over interior particles", "units": "1"}),
            "error_linf": (("space_dim", "operator", "distribution", "re_over_l0", "level"), error_linf, {
                "long_name": "relative L-infinity error over interior particles (max |error| / max |exact|)",
                "units": "1"}),
            "l0": (("space_dim", "level"), l0, {"long_name": "particle spacing", "units": "m"}),
            "per_side": (("space_dim", "level"), np.array([levels.per_side[dim] for dim in dims], dtype=np.int64),
                         {"long_name": "particles per side of the box"}),
            "interior_particles": (("space_dim", "distribution", "re_over_l0", "level"), interior_count, {
                "long_name": "particles farther than re + 2 l0 from the box faces"}),
            "jitter": ("distribution", [x.jitter for x in distributions], {
                "long_name": "uniform jitter amplitude per coordinate", "units": "l0",
                "comment": "NaN for the relaxed distribution (particles after a hydrostatic settling run)"}),
            "option": ("operator", [op.option for op in OPERATORS]),
            "equation": ("operator", [f"{op.source} {op.equation}" for op in OPERATORS]),
            "family": ("operator", [op.family for op in OPERATORS]),
            "paper_form": ("operator", np.array([op.paper for op in OPERATORS], dtype=np.int8), {
                "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "variant_added_here as_printed"}),
            "field": ("operator", [op.smooth_field(2).name for op in OPERATORS]),
            "note": ("operator", [op.note for op in OPERATORS]),
        },
        coords={"space_dim": dims, "operator": [op.name for op in OPERATORS],
                "distribution": [x.name for x in distributions], "re_over_l0": list(re_over_l0),
                "level": np.arange(nlevel)},
        attrs={"edge_margin": f"re + {EDGE_MARGIN_OVER_L0:g} l0", "fit_levels": FIT_LEVELS,
               "round_off_floor": ROUND_OFF, "exact_ratio_tolerance": EXACT_RATIO,
               "box": f"[0, {dist.BOX:g}]^dim, particles at cell centres",
               "seed": dist.SEED},
    )
    return ds


def assess(ds: xr.Dataset) -> xr.Dataset:
    """Adds observed orders, expected orders, thresholds and pass/miss flags to a dataset that
    holds the errors (from :func:`convergence`) and the consistency ratios (from :func:`consistency`)."""
    orders = {}
    for norm in ("l2", "linf"):
        orders[norm] = xr.apply_ufunc(observed_order, ds.l0, ds[f"error_{norm}"], input_core_dims=[["level"], ["level"]],
                                      vectorize=True)
    by_name = {op.name: op for op in OPERATORS}
    rule_key = np.empty((ds.sizes["operator"], ds.sizes["distribution"]), dtype=object)
    low = np.full(rule_key.shape, np.nan)
    high = np.full(rule_key.shape, np.nan)
    for o, name in enumerate(ds.operator.values):
        for g, jitter in enumerate(ds.jitter.values):
            rule_key[o, g], low[o, g], high[o, g] = order_rule(by_name[name], float(jitter))
    expected = _expected_orders(ds, by_name)
    gated = np.isfinite(low)[None, :, :, None]
    order_l2, order_linf = orders["l2"].values, orders["linf"].values
    def within(order):
        return (order >= low[None, :, :, None]) & (order <= high[None, :, :, None])
    check = np.where(gated, np.where(within(order_l2) & within(order_linf), PASS, MISS), NOT_GATED).astype(np.int8)
    dims4 = ("space_dim", "operator", "distribution", "re_over_l0")
    return ds.assign(
        observed_order_l2=(dims4, order_l2, {"long_name": f"least-squares slope of log error_l2 vs log l0, "
                                                          f"{FIT_LEVELS} finest levels"}),
        observed_order_linf=(dims4, order_linf, {"long_name": f"least-squares slope of log error_linf vs log l0, "
                                                              f"{FIT_LEVELS} finest levels"}),
        expected_order=(dims4, expected, {"long_name": "order predicted from the lattice consistency ratios "
                                                       "(NaN: no prediction)"}),
        order_min=(("operator", "distribution"), low, {"long_name": "lowest accepted observed order"}),
        order_max=(("operator", "distribution"), high, {"long_name": "highest accepted observed order"}),
        order_rule=(("operator", "distribution"), [[RULES[k] for k in row] for row in rule_key]),
        order_check=(dims4, check, {"long_name": "both observed orders within [order_min, order_max]",
                                    "flag_values": np.array([NOT_GATED, MISS, PASS], dtype=np.int8),
                                    "flag_meanings": "not_gated miss pass"}),
    )


def _expected_orders(ds: xr.Dataset, by_name: dict[str, Operator]) -> np.ndarray:
    """2 where every consistency field of the smooth field's kind (solenoidal or not) is exact on
    the regular lattice, 0 where one is not; on perturbed lattices 1 for an operator exact for
    linear fields anywhere, NaN for the others; NaN for the number density."""
    expected = np.full((ds.sizes["space_dim"], ds.sizes["operator"], ds.sizes["distribution"],
                        ds.sizes["re_over_l0"]), np.nan)
    regular = np.flatnonzero(ds.jitter.values == 0.0)
    for o, name in enumerate(ds.operator.values):
        op = by_name[name]
        if op.family in ("number_density", "identity"):
            continue
        smooth = op.smooth_field(2)
        relevant = [f(2).name for f in op.consistency_fields
                    if not isinstance(smooth, VectorField) or f(2).is_solenoidal == smooth.is_solenoidal]
        checks = [f"{name}:{field}" for field in relevant]
        ratio = ds.consistency_ratio.sel(consistency_check=checks)
        residual = ds.consistency_residual.sel(consistency_check=checks)
        exact = ((abs(ratio - 1.0) <= EXACT_RATIO) & (residual <= EXACT_RATIO)).all("consistency_check")
        expected[:, o, regular, :] = np.where(exact.values, 2.0, 0.0)[:, None, :]
        if op.linear_exact:
            expected[:, o, ds.jitter.values > 0.0, :] = 1.0
    return expected
