"""Solution verification by the Grid Convergence Index.

The three-grid procedure of Celik, Ghia, Roache, Freitas, Coleman & Raad (2008), "Procedure for
estimation and reporting of uncertainty due to discretization in CFD applications", J. Fluids Eng.
130, 078001, the ASME form of Roache's GCI. For particles the resolution h is the particle spacing
dx; h1 < h2 < h3 are the fine, medium and coarse runs and phi1, phi2, phi3 one quantity from each.

    r21 = h2/h1, r32 = h3/h2                      refinement ratios (>= 1.5 here)
    eps21 = phi2 - phi1, eps32 = phi3 - phi2, s = sign(eps32/eps21)
    p = |ln|eps32/eps21| + q(p)| / ln r21,  q(p) = ln((r21^p - s)/(r32^p - s))   (Celik Eq. 3)
    phi_ext21 = (r21^p phi1 - phi2)/(r21^p - 1)                                   (Eq. 4)
    e_a21 = |(phi1 - phi2)/phi1|, e_ext21 = |(phi_ext21 - phi1)/phi_ext21|        (Eq. 5)
    GCI_fine21 = 1.25 e_a21/(r21^p - 1)   (safety factor 1.25 for three or more grids)

p is the fixed point of the first line, iterated from q = 0; q vanishes identically when
r21 = r32, and the iteration then ends after one step. The relative errors are fractions, not
per cent; a relative error whose denominator is zero is NaN.

Convergence class from R = eps21/eps32 (Celik et al. 2008; Roache's ratio):

- monotonic, 0 < R < 1: the differences shrink with one sign; all of the above is computed.
- oscillatory, R < 0: the differences alternate in sign. Celik et al. still compute p with s = -1
  (their Table 1, third column) and flag the case; so does this module, and the class travels
  with the numbers so a report can mark them.
- divergent, R >= 1: the differences do not shrink (R = 1, equal differences, is counted here:
  no order can be observed). Also eps32 = 0 with eps21 != 0 (R infinite): the medium and coarse
  runs agree and the fine run moves away from them. p, phi_ext21, e_ext21 and the GCI are NaN.
- converged, eps21 = 0 (R = 0, or 0/0 when all three agree): the fine and medium runs agree to
  the last bit, so e_a21 = 0 but no order can be observed; p, phi_ext21, e_ext21 and the GCI are NaN.

For the last two classes, and whenever eps21 or eps32 is close to zero, Celik et al. note that the
procedure does not work: it may mean oscillatory convergence or, rarely, that the exact solution
has been reached; they recommend repeating the study with another refinement ratio and, where that
is not possible, reporting the result as uncertain. The NaN fields are that report.

A fixed-point iteration that does not settle within ORDER_MAX_ITERATIONS (or leaves the domain of
q) sets ``order_converged = False`` and NaN for p and everything derived from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import astuple, dataclass, fields

import numpy as np
import xarray as xr

#: refinement ratio at least 1.5, stricter than Celik et al. (2008), who ask for more than 1.3
MIN_REFINEMENT_RATIO = 1.5
#: relative slack of that check, so that spacings chosen in ratio 1.5 pass when their quotient
#: rounds below it (0.009 / 0.006 = 1.4999999999999998 in binary floating point)
RATIO_ROUNDING = 1e-12
#: Celik et al. (2008), Eq. 5: the GCI safety factor for three grids (Roache)
SAFETY_FACTOR = 1.25
#: the iteration stops when two iterates of p differ by at most this (p is of order 1)
ORDER_TOLERANCE = 1e-13
ORDER_MAX_ITERATIONS = 200

CLASSES = ("monotonic", "oscillatory", "divergent", "converged")
REFERENCE = ("Celik, I. B., Ghia, U., Roache, P. J., Freitas, C. J., Coleman, H. & Raad, P. E. (2008): "
             "Procedure for estimation and reporting of uncertainty due to discretization in CFD applications. "
             "J. Fluids Eng. 130, 078001")


@dataclass(frozen=True)
class GCIResult:
    """The three-grid study of one quantity; see the module docstring for every formula."""

    h1: float
    h2: float
    h3: float
    phi1: float
    phi2: float
    phi3: float
    r21: float
    r32: float
    eps21: float
    eps32: float
    #: eps21/eps32; NaN when eps32 = 0
    convergence_ratio: float
    convergence_class: str
    observed_order: float
    phi_ext21: float
    e_a21: float
    e_ext21: float
    gci_fine21: float
    order_iterations: int
    order_converged: bool


def _relative(difference: float, reference: float) -> float:
    return abs(difference / reference) if reference != 0 else math.nan


def convergence_class(eps21: float, eps32: float) -> str:
    """monotonic, oscillatory, divergent or converged from R = eps21/eps32 (module docstring)."""
    if eps21 == 0:
        return "converged"
    if eps32 == 0:
        return "divergent"
    ratio = eps21 / eps32
    if ratio < 0:
        return "oscillatory"
    return "monotonic" if ratio < 1 else "divergent"


def observed_order(r21: float, r32: float, eps21: float, eps32: float) -> tuple[float, int, bool]:
    """(p, iterations, converged) of the fixed point p = |ln|eps32/eps21| + q(p)| / ln r21 with
    q(p) = ln((r21^p - s)/(r32^p - s)), s = sign(eps32/eps21) (Celik et al. 2008, Eq. 3), from q = 0.
    Needs eps21 and eps32 non-zero."""
    sign = math.copysign(1.0, eps32 / eps21)
    log_ratio = math.log(abs(eps32 / eps21))
    order = abs(log_ratio) / math.log(r21)
    for iteration in range(1, ORDER_MAX_ITERATIONS + 1):
        numerator, denominator = r21**order - sign, r32**order - sign
        if numerator <= 0 or denominator <= 0:
            return math.nan, iteration, False
        updated = abs(log_ratio + math.log(numerator / denominator)) / math.log(r21)
        if abs(updated - order) <= ORDER_TOLERANCE:
            return (updated, iteration, True) if updated > 0 else (math.nan, iteration, False)
        order = updated
    return math.nan, ORDER_MAX_ITERATIONS, False


def grid_convergence_index(h: tuple[float, float, float], phi: tuple[float, float, float],
                           min_ratio: float = MIN_REFINEMENT_RATIO) -> GCIResult:
    """The three-grid GCI study of one quantity: resolutions ``h = (h1, h2, h3)``, fine to coarse,
    and the values ``phi = (phi1, phi2, phi3)`` on them. Refuses (ValueError) a refinement ratio
    below ``min_ratio`` (by default MIN_REFINEMENT_RATIO, 1.5)."""
    h1, h2, h3 = (float(v) for v in h)
    phi1, phi2, phi3 = (float(v) for v in phi)
    if not 0 < h1 < h2 < h3:
        raise ValueError(f"resolutions must be 0 < h1 < h2 < h3 (fine to coarse), got {h1:g}, {h2:g}, {h3:g}")
    r21, r32 = h2 / h1, h3 / h2
    for name, ratio in (("r21 = h2/h1", r21), ("r32 = h3/h2", r32)):
        if ratio < min_ratio * (1.0 - RATIO_ROUNDING):
            raise ValueError(f"refinement ratio {name} = {ratio:.4g} is below {min_ratio:g}: "
                             f"a GCI study needs each ratio >= {min_ratio:g}")
    eps21, eps32 = phi2 - phi1, phi3 - phi2
    kind = convergence_class(eps21, eps32)
    order, iterations, settled = math.nan, 0, False
    if kind in ("monotonic", "oscillatory"):
        order, iterations, settled = observed_order(r21, r32, eps21, eps32)
    e_a21 = _relative(phi1 - phi2, phi1)
    phi_ext = e_ext = gci = math.nan
    if settled:
        growth = r21**order
        phi_ext = (growth * phi1 - phi2) / (growth - 1)
        e_ext = _relative(phi_ext - phi1, phi_ext)
        gci = SAFETY_FACTOR * e_a21 / (growth - 1)
    return GCIResult(h1, h2, h3, phi1, phi2, phi3, r21, r32, eps21, eps32,
                     eps21 / eps32 if eps32 != 0 else math.nan, kind, order, phi_ext, e_a21, e_ext, gci,
                     iterations, settled)


#: (long_name, units) of the fields; "quantity" means the units of the quantity (quantity_units)
_FIELD_ATTRS = {
    "h1": ("fine particle spacing dx", "m"),
    "h2": ("medium particle spacing dx", "m"),
    "h3": ("coarse particle spacing dx", "m"),
    "phi1": ("value on the fine run", "quantity"),
    "phi2": ("value on the medium run", "quantity"),
    "phi3": ("value on the coarse run", "quantity"),
    "r21": ("refinement ratio h2/h1", "1"),
    "r32": ("refinement ratio h3/h2", "1"),
    "eps21": ("phi2 - phi1", "quantity"),
    "eps32": ("phi3 - phi2", "quantity"),
    "convergence_ratio": ("R = eps21/eps32 (NaN when eps32 = 0)", "1"),
    "observed_order": ("apparent order p of Celik et al. (2008), Eq. 3", "1"),
    "phi_ext21": ("Richardson-extrapolated value (r21^p phi1 - phi2)/(r21^p - 1)", "quantity"),
    "e_a21": ("approximate relative error |(phi1 - phi2)/phi1|", "1"),
    "e_ext21": ("extrapolated relative error |(phi_ext21 - phi1)/phi_ext21|", "1"),
    "gci_fine21": (f"fine-grid convergence index {SAFETY_FACTOR:g} e_a21/(r21^p - 1), a fraction", "1"),
    "order_iterations": ("fixed-point iterations for p", None),
}


def solution_verification_dataset(results: Mapping[str, GCIResult], units: Mapping[str, str], case: str) -> xr.Dataset:
    """One Dataset over ``quantity`` (the keys of ``results``), one variable per field of
    :class:`GCIResult`, CF attributes; ``units[quantity]`` gives the units of phi, eps and phi_ext,
    kept in ``quantity_units`` because one variable spans quantities of different units. The
    layout of the V&V archive's ``/solution_verification/<case>`` group."""
    names = list(results)
    rows = [astuple(results[n]) for n in names]
    columns = {f.name: [row[i] for row in rows] for i, f in enumerate(fields(GCIResult))}
    variables = {}
    for name, (long_name, field_units) in _FIELD_ATTRS.items():
        attrs = {"long_name": long_name}
        if field_units == "quantity":
            attrs["comment"] = "in the units given by quantity_units"
        elif field_units is not None:
            attrs["units"] = field_units
        dtype = np.int64 if name == "order_iterations" else np.float64
        variables[name] = ("quantity", np.array(columns[name], dtype=dtype), attrs)
    variables["convergence_class"] = ("quantity", np.array([CLASSES.index(c) for c in columns["convergence_class"]],
                                                           dtype=np.int8), {
        "long_name": "convergence class from R = eps21/eps32 (mpsval.vv.gci)",
        "flag_values": np.arange(len(CLASSES), dtype=np.int8), "flag_meanings": " ".join(CLASSES)})
    variables["order_converged"] = ("quantity", np.array(columns["order_converged"], dtype=np.int8), {
        "long_name": f"fixed-point iteration for p settled to {ORDER_TOLERANCE:g} within {ORDER_MAX_ITERATIONS} steps",
        "flag_values": np.array([0, 1], dtype=np.int8), "flag_meanings": "no yes"})
    variables["quantity_units"] = ("quantity", [units[n] for n in names], {"long_name": "units of the quantity"})
    return xr.Dataset(variables, coords={"quantity": names},
                      attrs={"title": f"solution verification of {case}: Grid Convergence Index",
                             "case": case, "references": REFERENCE, "safety_factor": SAFETY_FACTOR,
                             "min_refinement_ratio": MIN_REFINEMENT_RATIO,
                             "order_tolerance": ORDER_TOLERANCE, "order_max_iterations": ORDER_MAX_ITERATIONS})
