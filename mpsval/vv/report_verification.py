"""The verification sections of the V&V report, from the ``/convergence`` and ``/conservation``
groups of the V&V archive: the findings on the paper's printed formulas (Eqs. 14, 18, 25, 26) with
the measured lattice consistency ratios, the operator verification (order checks, consistency
ratios, convergence tables and plots) and momentum conservation (table and plot).
:mod:`mpsval.vv.report` places them in the report.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import xarray as xr

from mpsval.vv import report_plots as plots
from mpsval.vv.report_document import PLOT_DIR, Bullets, Cell, Figure, Heading, Table, Text, format_number

#: the text of an order check flag of /convergence: not gated, missed, passed
CHECK_TEXT = {-1: "—", 0: "**MISS**", 1: "pass"}


# --- findings on the printed formulas -------------------------------------------------------------------

@dataclass(frozen=True)
class Finding:
    """A printed formula of Gotoh & Khayyer (2008) whose lattice consistency ratio is not 1: the
    registry operator that implements it as printed, the variant added, and the factor that turns
    the operator's ratio into the formula's (Eq. 26 is +rho/(n0 dt) Dn/Dt of Eq. 25, where the
    linearisation of Eq. 10 gives -rho/(n0 dt) Dn/Dt, so its ratio is minus that of Eq. 25)."""

    equation: str
    formula: str
    printed: str
    variant: str
    factor: float = 1.0
    explanation: str = ""


FINDINGS = (
    Finding("Eq. 14", "CMPS pressure gradient", "gradient_cmps", "gradient_cmps_corrected"),
    Finding("Eq. 18", "SBV viscous term (kernel derivative)", "viscous_sbv", "viscous_sbv_normalised"),
    Finding("Eq. 25", "Dn/Dt of the HS source against -n0 div u", "number_density_rate",
            "number_density_rate_normalised"),
    Finding("Eq. 26", "HS PPE source rho/(n0 dt) Dn/Dt against the linearised Eq. 10", "number_density_rate",
            "number_density_rate_normalised", -1.0,
            "printed: +rho/(n0 dt) Dn/Dt, the linearisation of Eq. 10: -rho/(n0 dt) Dn/Dt; the ratio is minus "
            "that of Eq. 25 (compression gives suction). The variant `ppe_source = hs-normalised` takes the "
            "physical sign and the normalised Dn/Dt (ratio of `number_density_rate_normalised`)."),
)


def _ratio_text(conv: xr.Dataset, op: str, dim, re, factor: float) -> str:
    """The consistency ratio of ``op`` (times ``factor``), a range when it has several fields."""
    checks = [c for c, o in zip(conv.consistency_check.values, conv.check_operator.values, strict=True) if o == op]
    if not checks:
        return "not in this archive"
    values = factor * conv.consistency_ratio.sel(space_dim=dim, re_over_l0=re, consistency_check=checks).values
    exact = float(conv.attrs.get("exact_ratio_tolerance", 1e-10))
    values = np.where(abs(values) <= exact, 0.0, values)
    low, high = float(np.min(values)), float(np.max(values))
    return f"{low:.4g}" if abs(high - low) <= exact else f"{low:.4g} … {high:.4g}"


def findings(conv: xr.Dataset) -> list:
    """The section on the printed formulas: their lattice consistency ratios and those of their variants."""
    known = set(conv.operator.values)
    settings = [(d, r) for d in conv.space_dim.values for r in conv.re_over_l0.values]
    header = ["equation", "formula", "form", "operator"] + [f"{plots.dim_label(d)} re/l0={r:g}" for d, r in settings]
    rows, notes = [], []
    for f in FINDINGS:
        for form, op, factor in (("as printed", f.printed, f.factor), ("variant", f.variant, 1.0)):
            option = str(conv.option.sel(operator=op).item()) if op in known else "—"
            rows.append([f.equation, f.formula, form, f"`{op}` ({option})"]
                        + [_ratio_text(conv, op, d, r, factor) for d, r in settings])
        note = f.explanation or (str(conv.note.sel(operator=f.printed).item()) if f.printed in known else "")
        notes.append(f"{f.equation} ({f.formula}): {note}")
    return [Heading(2, "Findings on the printed formulas"),
            Text("Lattice consistency ratios (discrete / exact on the interior of the regular lattice for a polynomial "
                 "field; 1 = consistent) of the formulas of Gotoh & Khayyer (2008) as printed and of the variant added "
                 "for each; a range spans the fields of the check. From `/convergence` (`consistency_ratio`)."),
            Table(header, rows), Bullets(notes)]


# --- operator verification ------------------------------------------------------------------------------

def _gates(conv: xr.Dataset) -> list:
    checks = conv.order_check
    passed, missed = int((checks == 1).sum()), int((checks == 0).sum())
    blocks = [Heading(3, "Order checks"),
              Text(f"{passed + missed} gated cases (regular lattice): {passed} pass, {missed} miss. A case passes when "
                   "both observed orders (L2 and L-infinity, least squares over the three finest levels) lie in the "
                   "accepted range. Rules:"),
              Bullets(list(dict.fromkeys(str(r) for r in conv.order_rule.values.ravel())))]
    if missed:
        misses = []
        for index in zip(*np.nonzero(checks.values == 0), strict=False):
            case = checks[index]
            dim, op, distribution, re = (case[c].item() for c in ("space_dim", "operator", "distribution", "re_over_l0"))
            sel = {"space_dim": dim, "operator": op, "distribution": distribution, "re_over_l0": re}
            misses.append(f"`{op}` ({conv.option.sel(operator=op).item()}), {plots.dim_label(dim)}, {distribution}, "
                          f"re/l0 = {re:g}: order L2 {format_number(conv.observed_order_l2.sel(sel).item(), '.3f')}, "
                          f"L-inf {format_number(conv.observed_order_linf.sel(sel).item(), '.3f')}; accepted "
                          f"{conv.order_min.sel(operator=op, distribution=distribution).item():g} to "
                          f"{conv.order_max.sel(operator=op, distribution=distribution).item():g}")
        blocks += [Text("Misses:"), Bullets(misses)]
    return blocks


def _ratio_cell(ratio: float, residual: float, exact: float) -> str:
    """A consistency ratio as text; ``exact`` is the archive's tolerance for "exact"."""
    if abs(ratio - 1.0) <= exact and residual <= exact:
        text = "1 (exact)"
    elif abs(ratio) <= exact:
        text = "0 (round-off)"
    else:
        text = f"{ratio:.4f}"
    return text if residual <= exact else f"{text} ± {residual:.3f}"


def _ratio_rows(conv: xr.Dataset, ratio: str, residual: str) -> list[list[str]]:
    exact = float(conv.attrs["exact_ratio_tolerance"])
    rows = []
    for check in conv.consistency_check.values:
        cells = [_ratio_cell(conv[ratio].sel(space_dim=d, consistency_check=check, re_over_l0=r).item(),
                             conv[residual].sel(space_dim=d, consistency_check=check, re_over_l0=r).item(), exact)
                 for d in conv.space_dim.values for r in conv.re_over_l0.values]
        rows.append([f"`{conv.check_operator.sel(consistency_check=check).item()}`",
                     str(conv.check_field.sel(consistency_check=check).item())] + cells)
    return rows


def _consistency(conv: xr.Dataset) -> list:
    header = ["operator", "field"] + [f"{plots.dim_label(d)} re/l0={r:g}" for d in conv.space_dim.values
                                      for r in conv.re_over_l0.values]
    exact = float(conv.attrs["exact_ratio_tolerance"])
    inexact = abs(conv.consistency_ratio - 1.0) > exact
    notes = [f"`{op}` ({conv.option.sel(operator=op).item()}): {conv.note.sel(operator=op).item()}"
             for op in conv.operator.values if bool((inexact & (conv.check_operator == op)).any())]
    differs = (abs(conv.rounded_consistency_ratio - conv.consistency_ratio) > exact) | \
              (conv.rounded_consistency_residual > exact + conv.consistency_residual)
    rounded = [row for row, check in zip(_ratio_rows(conv, "rounded_consistency_ratio", "rounded_consistency_residual"),
                                         conv.consistency_check.values, strict=False)
               if bool(differs.sel(consistency_check=check).any())]
    return [Heading(3, "Consistency ratios (regular lattice)"),
            Text("discrete / exact on the interior of the regular lattice for polynomial fields (least-squares "
                 "factor; `± x` is the relative residual that no scalar factor explains). Exact values: gradient "
                 "of the linear scalar, Laplacian of the quadratic scalar, -n0 div u of the linear velocity for "
                 "Dn/Dt, div(2 nu S) of the quadratic velocities for the viscous terms (nu lap u when solenoidal)."),
            Table(header, _ratio_rows(conv, "consistency_ratio", "consistency_residual")),
            Heading(4, "Operators whose ratio is not 1, and what was done"), Bullets(notes),
            Heading(4, "Positions that are not binary fractions"),
            Text("The same ratios on a lattice whose spacing is not a binary fraction (unit box): neighbours at "
                 "exactly r = re (re/l0 = 4) then enter or not by round-off. Rows that differ from the table above:"),
            Table(header, rounded) if rounded else Text("none.")]


def _convergence(conv: xr.Dataset, out: Path) -> list:
    blocks = [Heading(3, "Convergence"),
              Text(f"Relative errors over interior particles (farther than {conv.attrs.get('edge_margin')} from the "
                   f"faces of the box {conv.attrs.get('box')}), refinement at fixed re/l0.")]
    for op in conv.operator.values:
        one = conv.sel(operator=op)
        figure = plots.plot_convergence(conv, op, out / PLOT_DIR / f"convergence_{op}.png")
        blocks += [Heading(4, f"`{op}`: {one.option.item()}, {one.equation.item()}"), Text(f"Field: {one.field.item()}."),
                   Figure(f"{PLOT_DIR}/{figure.name}", f"{op}: L2 error against l0 with order-1 and order-2 guides")]
        for dim in conv.space_dim.values:
            header = ["dim", "distribution", "re/l0"] + [f"L2 N={n}" for n in one.per_side.sel(space_dim=dim).values] \
                + ["L-inf finest", "order L2", "order L-inf", "expected", "accepted", "check"]
            rows = []
            for distribution in conv.distribution.values:
                for re in conv.re_over_l0.values:
                    case = one.sel(space_dim=dim, distribution=distribution, re_over_l0=re)
                    low, high = case.order_min.item(), case.order_max.item()
                    accepted = "—" if math.isnan(low) else f"{low:g}–{high:g}"
                    flag = int(case.order_check.item())
                    rows.append([plots.dim_label(dim), str(distribution), f"{re:g}"]
                                + [format_number(e, ".2e") for e in case.error_l2.values]
                                + [format_number(case.error_linf.values[-1], ".2e"),
                                   format_number(case.observed_order_l2.item(), ".2f"),
                                   format_number(case.observed_order_linf.item(), ".2f"),
                                   format_number(case.expected_order.item(), ".0f"), accepted,
                                   Cell(CHECK_TEXT[flag], {1: "met", 0: "missed"}.get(flag, ""))])
            blocks.append(Table(header, rows))
    return blocks


def operator_verification(conv: xr.Dataset, out: Path) -> list:
    """The section on the operators: order checks, consistency ratios, convergence tables and plots."""
    return [Heading(2, "Operator verification")] + _gates(conv) + _consistency(conv) + _convergence(conv, out)


# --- conservation ---------------------------------------------------------------------------------------

def momentum_conservation(cons: xr.Dataset, out: Path) -> list:
    """The section on the pairwise momentum sums of every method, with their plot."""
    bound = float(cons.conserved_bound)
    rows = []
    for dim in cons.space_dim.values:
        for method in cons.method.values:
            one = cons.sel({"space_dim": dim, "method": method})
            pairs = ("antisymmetric" if one.pairs_antisymmetric.item() else "not antisymmetric") + \
                    (", radial" if one.pairs_radial.item() else "")
            extra = str(one.with_options.item()) if "with_options" in one else ""
            cells = []
            for value in (one.pairwise_linear_momentum.item(), one.pairwise_angular_momentum.item()):
                conserved = value <= bound
                cells.append(Cell(f"{value:.2e} ({'conserved' if conserved else 'not conserved'})",
                                  "" if conserved else "reported"))
            rows.append([plots.dim_label(dim), f"{one.concern.item()} = {one.option_value.item()}" + (f", {extra}" if extra else ""),
                         str(int(one.particles.item())), *cells, pairs])
    figure = plots.plot_momentum(cons, out / PLOT_DIR / "momentum.png")
    return [Heading(2, "Momentum conservation"),
            Text(f"|sum F_i| / sum |F_i| and |sum r_i x F_i| / sum |r_i| |F_i| on a random cloud "
                 f"({cons.attrs.get('cloud')}), re/l0 = {cons.attrs.get('re_over_l0')}; conserved means <= {bound:g}. "
                 "The standard gradient is the negative control."),
            Table(["dim", "method", "particles", "linear", "angular", "pair forces"], rows),
            Figure(f"{PLOT_DIR}/{figure.name}", "pairwise momentum sums of every method (exact zeros drawn at the "
                   "left edge), dashed: the conserved bound")]
