"""The discrete operators under verification, each paired with the exact value it approximates.

Every entry names the method option it implements (``concern = value``), its
equation in Gotoh & Khayyer (2008) or in the later paper it names (``source``), the smooth
field of the convergence study and the polynomial fields of the consistency ratios. Variants
that are not in the paper (``paper = False``) were added because the paper's form has a lattice
consistency ratio other than 1; ``fortran/mps_operators.f90`` (``mps_laplacian_hl.f90`` for HL)
derives them. ``option`` reads "concern = value[, value]" with the values of
:data:`mpsval.options.CHOICES` that use the operator; the number density, which every method
uses, has a label in parentheses instead. The space-potential entries and the virtual-surface
Laplacian entries (family ``identity``) compare the term or the completed PPE row with the
atmosphere's particles it stands for, on the liquid below a plane (``rows``), rather than with an
exact derivative; the virtual-surface number density compares the completed n* with n0 there.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import ROLE_DIRICHLET, ROLE_UNKNOWN
from mpsval.method.options import MethodOptions
from mpsval.method.ppe import add_to_diagonal
from mpsval.vv import manufactured as mf

#: viscosity of the viscous-term checks; the operators are linear in nu
NU = 1.0
#: eigenvalue ratio below which the gradient correction falls back to the lattice value: the
#: method's default, so that the checks measure what a run uses
GC_EIGENVALUE_RATIO = MethodOptions().gradient_correction_eigenvalue_ratio


@dataclass(frozen=True)
class Stencil:
    """Particles, their neighbour list and the reference-lattice constants at one re and l0."""

    pos: np.ndarray
    nbrs: fk.Neighbours
    re: float
    n0: float
    lam: float
    sum_inv_r: float
    re_over_l0: float
    l0: float

    @classmethod
    def build(cls, pos: np.ndarray, nbrs: fk.Neighbours, re_over_l0: float, l0: float) -> Stencil:
        dim = pos.shape[1]
        n0, lam = fk.reference_lattice(dim, re_over_l0, l0)
        return cls(pos, nbrs, re_over_l0 * l0, n0, lam, fk.lattice_inverse_distance_sum(dim, re_over_l0, l0),
                   re_over_l0, l0)


@dataclass(frozen=True)
class Operator:
    """One discrete operator and its exact counterpart."""

    name: str
    option: str
    equation: str
    family: str
    paper: bool
    smooth_field: Callable[[int], object]
    consistency_fields: tuple[Callable[[int], object], ...]
    discrete: Callable[[Stencil, object], np.ndarray]
    exact: Callable[[Stencil, object], np.ndarray]
    #: what the consistency ratios mean for this operator and what was done about them
    note: str
    #: the particles where the operator is defined (None: all); checks use the interior ones among them
    rows: Callable[[Stencil], np.ndarray] | None = None
    #: exact for linear fields on any distribution (difference form with the gradient correction),
    #: so first order on perturbed lattices (mpsval.vv.convergence.order_rule)
    linear_exact: bool = False
    #: the publication whose equation ``equation`` numbers
    source: str = "Gotoh & Khayyer (2008)"


def uniform(dim: int) -> mf.ScalarField:
    """The field of the number-density check: a uniform particle concentration, n = n0."""
    return mf.ScalarField("uniform", dim, mf.sp.Integer(1))


def _exact_number_density(s: Stencil, _field) -> np.ndarray:
    return np.full(len(s.pos), s.n0)


def _exact_gradient(s: Stencil, field) -> np.ndarray:
    return field.gradient(s.pos)


def _exact_laplacian(s: Stencil, field) -> np.ndarray:
    return field.laplacian(s.pos)


def _exact_stress_divergence(s: Stencil, field) -> np.ndarray:
    """(1/rho) div T with T = 2 mu S (Eqs. 15-16), which is nu lap u for a solenoidal u."""
    return NU * field.stress_divergence(s.pos)


def _exact_rate(s: Stencil, field) -> np.ndarray:
    """Dn/Dt = -n0 div u (continuity, Eq. 22)."""
    return -s.n0 * field.divergence(s.pos)


_VISCOUS_FIELDS = (mf.shear_quadratic_velocity, mf.stream_quadratic_velocity, mf.compressible_quadratic_velocity)

def _scalar(kernel_call):
    """discrete(stencil, field) for an operator on the field's values."""
    return lambda s, f: kernel_call(s, f.value(s.pos))


def _liquid(s: Stencil) -> np.ndarray:
    """The particles at or below the mid-height plane of the cloud: the liquid of the space-potential
    checks, whose atmosphere is the particles above it."""
    height = s.pos[:, -1]
    return height <= 0.5 * (height.min() + height.max())


def _under_atmosphere(s: Stencil, field) -> tuple[np.ndarray, float]:
    """The field's values with the atmosphere's particles at p_s, the field's minimum over the cloud
    (no pressure below the atmosphere's, as with clipped pressures), and p_s."""
    p = field.value(s.pos)
    p_s = float(p.min())
    p[~_liquid(s)] = p_s
    return p, p_s


#: the gradient kernel of each gradient form the space-potential term completes
_GRADIENTS = {"standard": fk.gradient_standard, "cmps": fk.gradient_cmps, "cmps-corrected": fk.gradient_cmps_corrected,
              "difference": fk.gradient_difference}


def _with_atmosphere(gradient: str):
    """exact(stencil, field): the gradient of the field under its atmosphere with the atmosphere's
    particles present."""
    def exact(s: Stencil, field) -> np.ndarray:
        return _GRADIENTS[gradient](s.pos, _under_atmosphere(s, field)[0], s.nbrs, s.re, s.n0)
    return exact


def _space_potential(gradient: str):
    """discrete(stencil, field): the gradient of the liquid alone (the atmosphere's particles
    removed) plus the space-potential term of its receivers, found by labelling the atmosphere
    Dirichlet; NaN on the atmosphere, where it is not defined."""
    def discrete(s: Stencil, field) -> np.ndarray:
        p, p_s = _under_atmosphere(s, field)
        liquid = _liquid(s)
        role = np.where(liquid, ROLE_UNKNOWN, ROLE_DIRICHLET).astype(np.int64)
        receives = np.ascontiguousarray(fk.space_potential_receivers(s.pos, role, s.nbrs, s.re)[liquid])
        pos, p = np.ascontiguousarray(s.pos[liquid]), np.ascontiguousarray(p[liquid])
        nbrs = fk.neighbours(pos, s.re)
        grad = np.full(s.pos.shape, np.nan)
        grad[liquid] = (_GRADIENTS[gradient](pos, p, nbrs, s.re, s.n0)
                        + fk.space_potential_gradient(pos, p, receives, nbrs, s.re, s.n0, gradient, p_s))
        return grad
    return discrete


_SPACE_POTENTIAL_NOTE = (
    "An identity, not an approximation of a derivative: below a plane, the gradient of the liquid with "
    "the particles above the plane removed plus the space-potential term equals the same gradient with "
    "those particles present at the atmospheric pressure (the field's minimum), wherever the full "
    "support is point-symmetric: ratio 1 on the lattice. On perturbed lattices the void's kernel sum is "
    "no longer -d_i, and the error records how far the term is from real atmosphere particles; the "
    "standard form stays exact there, its void factor p_s - min(p-hat_i, p_s) being 0 when p >= p_s.")


def _space_potential_entry(gradient: str, equation: str) -> Operator:
    return Operator(
        f"space_potential_{gradient.replace('-', '_')}", f"free_surface_stabilisation = space-potential "
        f"(gradient = {gradient})", f"{equation} + space-potential term (after Tsuruta et al. 2015; derived here)",
        "identity", False, mf.smooth_scalar, (mf.linear_scalar,), _space_potential(gradient),
        _with_atmosphere(gradient), _SPACE_POTENTIAL_NOTE, _liquid)
def _virtual_surface_rows(s: Stencil) -> np.ndarray:
    """The surface rows of the virtual-particle checks: the liquid particles (:func:`_liquid`) that
    the method's default criterion n* < beta n0 flags once the particles above the plane are gone,
    n* over the liquid alone within the stencil's re."""
    liquid = _liquid(s)
    pos = np.ascontiguousarray(s.pos[liquid])
    rows = np.zeros(len(s.pos), dtype=bool)
    rows[liquid] = fk.number_density(pos, fk.neighbours(pos, s.re), s.re) < MethodOptions().beta * s.n0
    return rows


def _under_virtual_atmosphere(s: Stencil, field) -> np.ndarray:
    """The field's values on the liquid and the atmosphere's p = 0 above the plane."""
    return np.where(_liquid(s), field.value(s.pos), 0.0)


def _virtual_laplacian(hl: bool):
    """discrete(stencil, field): the PPE rows of the liquid alone (every liquid particle an unknown,
    the particles above the plane removed) applied to the field, the surface rows completed by the
    virtual particles at p = 0 (W_void,i subtracted from the diagonal, as Simulation.ppe_matrix does);
    NaN off the surface rows."""
    def discrete(s: Stencil, field) -> np.ndarray:
        liquid, rows = _liquid(s), _virtual_surface_rows(s)
        pos = np.ascontiguousarray(s.pos[liquid])
        p = np.ascontiguousarray(field.value(pos))
        nbrs = fk.neighbours(pos, s.re)
        role = np.full(len(pos), ROLE_UNKNOWN, dtype=np.int64)
        surface = rows[liquid].astype(np.int64)
        if hl:
            dim = pos.shape[1]
            c = fk.hl_normalised_coefficient(dim, s.re, s.sum_inv_r)
            matrix, _ = fk.laplacian_matrix_hl(pos, role, p, nbrs, s.re, c)
            void = fk.void_weight_hl(pos, surface, nbrs, s.re, fk.lattice_hl_weight_sum(dim, s.re_over_l0, s.l0))
        else:
            c = 2.0 * pos.shape[1] / (s.n0 * s.lam)
            matrix, _ = fk.laplacian_matrix(pos, role, p, nbrs, s.re, s.n0, s.lam)
            void = fk.void_weight(pos, surface, nbrs, s.re, s.n0)
        add_to_diagonal(matrix, -c * void)
        lap = np.full(len(s.pos), np.nan)
        lap[liquid] = matrix @ p
        lap[~rows] = np.nan
        return lap
    return discrete


def _virtual_laplacian_exact(hl: bool):
    """exact(stencil, field): the same Laplacian over the whole cloud with the atmosphere's particles
    present at p = 0."""
    def exact(s: Stencil, field) -> np.ndarray:
        p = _under_virtual_atmosphere(s, field)
        if hl:
            return fk.laplacian_hl(s.pos, p, s.nbrs, s.re, fk.hl_normalised_coefficient(s.pos.shape[1], s.re, s.sum_inv_r))
        return fk.laplacian(s.pos, p, s.nbrs, s.re, s.n0, s.lam)
    return exact


def _virtual_number_density(s: Stencil, _field) -> np.ndarray:
    """n* of the liquid alone plus V_i = min(V_flat, max(n0 - n*, 0)) at its surface rows; NaN elsewhere."""
    liquid, rows = _liquid(s), _virtual_surface_rows(s)
    pos = np.ascontiguousarray(s.pos[liquid])
    nd = fk.number_density(pos, fk.neighbours(pos, s.re), s.re)
    flat = fk.lattice_surface_void_density(pos.shape[1], s.re_over_l0)
    completed = np.full(len(s.pos), np.nan)
    completed[liquid] = nd + fk.virtual_number_density(rows[liquid].astype(np.int64), nd, s.n0, flat)
    completed[~rows] = np.nan
    return completed


_VIRTUAL_LAPLACIAN_NOTE = (
    "An identity, not an approximation of a derivative: at the surface rows of the liquid below a plane "
    "(n* < beta n0 with the particles above it removed), the PPE row of the liquid alone with the void's "
    "weight deficit W_void,i = max(S - sum_j f_ij, 0) on its diagonal equals the same Laplacian with the "
    "particles above the plane present at p = 0, wherever the full support is the lattice: ratio 1. On "
    "perturbed lattices the deficit is no longer the weight of the missing particles, and the error "
    "records how far the completion is from real particles at 0. With the HL weight, which does not vanish "
    "at r = re, neighbours at exactly r = re move it (rounded_consistency_ratio at re = 4 l0).")


def _virtual_laplacian_entry(hl: bool) -> Operator:
    name, option, form = (("virtual_surface_laplacian_hl", "laplacian = hl, hl-normalised", "HL pair weights re/r^3")
                          if hl else ("virtual_surface_laplacian", "laplacian = standard", "Eq. 6"))
    return Operator(
        name, f"free_surface_stabilisation = virtual-particles ({option})",
        f"{form} + virtual particles at p = 0 (after Shibata et al. 2015; derived here)", "identity", False,
        mf.smooth_scalar, (mf.quadratic_scalar,), _virtual_laplacian(hl), _virtual_laplacian_exact(hl),
        _VIRTUAL_LAPLACIAN_NOTE, _virtual_surface_rows)


def gradient_with_correction(kernel, pos, p, nbrs, re, n0) -> np.ndarray:
    """A gradient kernel of fk with gradient_correction = gc: its Ds/n0 replaced by the corrective
    matrices (Khayyer & Gotoh 2011) over the same neighbours and re, at GC_EIGENVALUE_RATIO."""
    matrices, _ = fk.gradient_correction_matrices(pos, nbrs, re, n0, GC_EIGENVALUE_RATIO)
    return fk.corrected_gradient(kernel(pos, p, nbrs, re, n0), matrices, n0)


def _corrected(kernel):
    """discrete(stencil, field) of a gradient kernel with the gradient correction."""
    return _scalar(lambda s, p: gradient_with_correction(kernel, s.pos, p, s.nbrs, s.re, s.n0))


OPERATORS: tuple[Operator, ...] = (
    Operator(
        "number_density", "(number density: every method)", "Eq. 8", "number_density", True, uniform, (uniform,),
        _scalar(lambda s, _: fk.number_density(s.pos, s.nbrs, s.re)), _exact_number_density,
        "n0 is the lattice sum itself, so the interior of the regular lattice gives n0 exactly."),
    Operator(
        "gradient_standard", "gradient = standard", "Eqs. 4-5", "gradient", True, mf.smooth_scalar,
        (mf.linear_scalar,), _scalar(lambda s, p: fk.gradient_standard(s.pos, p, s.nbrs, s.re, s.n0)),
        _exact_gradient,
        "Ds/n0 is exact on the lattice: by its cubic symmetry sum w x^2/r^2 = n0/Ds; p-hat adds "
        "(p_i - p-hat_i) sum w r/r^2, which vanishes there."),
    Operator(
        "gradient_cmps", "gradient = cmps", "Eq. 14", "gradient", True, mf.smooth_scalar, (mf.linear_scalar,),
        _scalar(lambda s, p: fk.gradient_cmps(s.pos, p, s.nbrs, s.re, s.n0)), _exact_gradient,
        "Kept as printed. For a linear p, p - p-hat is one constant on the lattice, so Eq. 14 approximates "
        "the gradient of p - p-hat, not of p: ratio 0. Variant gradient = cmps-corrected added."),
    Operator(
        "gradient_cmps_corrected", "gradient = cmps-corrected", "Eq. 14 without p-hat", "gradient",
        False, mf.smooth_scalar, (mf.linear_scalar,),
        _scalar(lambda s, p: fk.gradient_cmps_corrected(s.pos, p, s.nbrs, s.re, s.n0)), _exact_gradient,
        "Eq. 14 without p-hat: equals Eq. 4 on the lattice and keeps equal, opposite, radial pair forces; "
        "its 2 p_i sum w r/r^2 term grows like 1/l0 on irregular particles."),
    Operator(
        "gradient_difference", "gradient = difference", "Eq. 4 with p-hat_i = p_i", "gradient", False,
        mf.smooth_scalar, (mf.linear_scalar,),
        _scalar(lambda s, p: fk.gradient_difference(s.pos, p, s.nbrs, s.re, s.n0)), _exact_gradient,
        "f_ij = p_j - p_i: equals Eq. 4 on the lattice; on irregular particles (Ds/n0) sum_j w r (x) r/r^2 "
        "differs from I and the error stays O(jitter) as l0 falls; the gradient correction removes it."),
    Operator(
        "gradient_difference_gc", "gradient_correction = gc (gradient = difference)",
        "Eq. 4 with p-hat_i = p_i, GC of Khayyer & Gotoh (2011)", "gradient", False, mf.smooth_scalar,
        (mf.linear_scalar,), _corrected(fk.gradient_difference), _exact_gradient,
        "C_i sum_j w (g.r) r/r^2 = g: exact for linear p on any distribution where M_i is inverted, so "
        "first order on perturbed lattices; C_i = (Ds/n0) I inside the lattice (ratio 1, order 2).",
        linear_exact=True),
    Operator(
        "gradient_standard_gc", "gradient_correction = gc (gradient = standard)",
        "Eqs. 4-5, GC of Khayyer & Gotoh (2011)", "gradient", False, mf.smooth_scalar, (mf.linear_scalar,),
        _corrected(fk.gradient_standard), _exact_gradient,
        "The difference form plus (p_i - p-hat_i) C_i sum_j w r/r^2: nothing on the lattice (ratio 1); on "
        "perturbed lattices an O(jitter) relative error that does not fall with l0."),
    Operator(
        "gradient_cmps_gc", "gradient_correction = gc (gradient = cmps)",
        "Eq. 14, GC of Khayyer & Gotoh (2011)", "gradient", False, mf.smooth_scalar, (mf.linear_scalar,),
        _corrected(fk.gradient_cmps), _exact_gradient,
        "The difference form plus C_i sum_j (2 p_i - p-hat_i - p-hat_j) w r/r^2, which cancels the linear "
        "gradient on the lattice as in Eq. 14 (ratio 0)."),
    Operator(
        "gradient_cmps_corrected_gc", "gradient_correction = gc (gradient = cmps-corrected)",
        "Eq. 14 without p-hat, GC of Khayyer & Gotoh (2011)", "gradient", False, mf.smooth_scalar,
        (mf.linear_scalar,), _corrected(fk.gradient_cmps_corrected), _exact_gradient,
        "The difference form plus 2 p_i C_i sum_j w r/r^2: nothing on the lattice (ratio 1); on perturbed "
        "lattices the term grows like p/l0, and GC breaks the pair antisymmetry (see conservation)."),
    Operator(
        "laplacian", "laplacian = standard", "Eqs. 6-7", "laplacian", True, mf.smooth_scalar,
        (mf.quadratic_scalar,), _scalar(lambda s, phi: fk.laplacian(s.pos, phi, s.nbrs, s.re, s.n0, s.lam)),
        _exact_laplacian,
        "With the lattice n0 and lambda of Eqs. 7-8 a quadratic is reproduced exactly."),
    Operator(
        "viscous_laplacian", "viscosity = laplacian", "Eq. 6 per component", "laplacian", True,
        mf.smooth_solenoidal_velocity, _VISCOUS_FIELDS,
        _scalar(lambda s, u: NU * fk.laplacian(s.pos, u, s.nbrs, s.re, s.n0, s.lam)), _exact_stress_divergence,
        "Exact for solenoidal quadratics; 0.5 on the compressible one because nu lap u omits the "
        "grad(div u) part of div(2 mu S)/rho (irrelevant for incompressible flow)."),
    Operator(
        "viscous_sbv", "viscosity = sbv", "Eqs. 15-18", "viscous", True, mf.smooth_solenoidal_velocity,
        _VISCOUS_FIELDS, _scalar(lambda s, u: fk.viscous_sbv(s.pos, u, s.nbrs, s.re, s.n0, NU)),
        _exact_stress_divergence,
        "Kept as printed. Negative because Eq. 18 prints minus the derivative of w(|r_j - r_i|) with "
        "respect to r_i; continuum factor -(dim+3)/(2(dim+2)) (-0.625 in 2-D, -0.6 in 3-D); on the lattice "
        "it depends on the field, the fourth lattice moment not being isotropic. Variant "
        "viscosity = sbv-normalised added."),
    Operator(
        "viscous_sbv_normalised", "viscosity = sbv-normalised", "Eqs. 15-17, true grad w, n_S",
        "viscous", False, mf.smooth_solenoidal_velocity, _VISCOUS_FIELDS,
        _scalar(lambda s, u: fk.viscous_sbv_normalised(s.pos, u, s.nbrs, s.re, s.sum_inv_r, NU)),
        _exact_stress_divergence,
        "True sign and the isotropic lattice normalisation n_S: right sign and scale, but no scalar makes "
        "it exact for every solenoidal quadratic on a cubic lattice (field-dependent ratios remain), and "
        "it gives grad(div u) about 2/(dim+3) of its weight relative to lap u."),
    Operator(
        "number_density_rate", "ppe_source = hs, hs-corrected (Dn/Dt)", "Eqs. 24-25", "rate", True,
        mf.smooth_velocity, (mf.linear_velocity,),
        _scalar(lambda s, u: fk.number_density_rate(s.pos, u, s.nbrs, s.re)), _exact_rate,
        "Kept as printed (it is the exact time derivative of the discrete n of Eq. 8). Against -n0 div u "
        "its lattice ratio is (re/dim) sum 1/r / n0, 1 only in the continuum. Variant "
        "number_density_rate_normalised (ppe_source = hs-normalised) added."),
    Operator(
        "number_density_rate_normalised", "ppe_source = hs-normalised (Dn/Dt)",
        "Eq. 25 x dim n0/(re sum 1/r)", "rate", False, mf.smooth_velocity, (mf.linear_velocity,),
        _scalar(lambda s, u: fk.number_density_rate_normalised(s.pos, u, s.nbrs, s.re, s.n0, s.sum_inv_r)),
        _exact_rate,
        "Eq. 25 times dim n0 / (re sum_lattice 1/r): exactly -n0 div u for linear u on the lattice."),
    _space_potential_entry("standard", "Eqs. 4-5"),
    _space_potential_entry("cmps", "Eq. 14"),
    _space_potential_entry("cmps-corrected", "Eq. 14 without p-hat"),
    _space_potential_entry("difference", "Eq. 4 with p-hat_i = p_i"),
    Operator(
        "laplacian_hl", "laplacian = hl", "HL, (5 - D) re/(n0 r^3) per pair", "laplacian", True, mf.smooth_scalar,
        (mf.quadratic_scalar,),
        _scalar(lambda s, phi: fk.laplacian_hl(s.pos, phi, s.nbrs, s.re, fk.hl_coefficient(s.pos.shape[1], s.n0))),
        _exact_laplacian,
        "Kept as published (the divergence of the kernel gradient). Its lattice ratio is (5 - D) re sum 1/r / "
        "(2D n0), which tends to (5 - D)/2 as re/l0 grows (1.5 in 2-D, 1 in 3-D): it does not converge at "
        "fixed re/l0. Variant laplacian = hl-normalised added.", source="Khayyer & Gotoh (2010)"),
    Operator(
        "laplacian_hl_normalised", "laplacian = hl-normalised", "HL pair weights re/r^3 x 2D/(re sum 1/r)",
        "laplacian", False, mf.smooth_scalar, (mf.quadratic_scalar,),
        _scalar(lambda s, phi: fk.laplacian_hl(s.pos, phi, s.nbrs, s.re,
                                               fk.hl_normalised_coefficient(s.pos.shape[1], s.re, s.sum_inv_r))),
        _exact_laplacian,
        "The HL pair weights with the constant 2D / (re sum_lattice 1/r) for (5 - D)/n0: exact for quadratics "
        "on the lattice. Like the published form, its weight 1/re^2 at r = re does not vanish, so neighbours at "
        "exactly r = re move it (rounded_consistency_ratio at re = 4 l0).", source="Khayyer & Gotoh (2010)"),
    _virtual_laplacian_entry(hl=False),
    _virtual_laplacian_entry(hl=True),
    Operator(
        "virtual_surface_number_density", "free_surface_stabilisation = virtual-particles (number density)",
        "Eq. 8 + V_i = min(V_flat, max(n0 - n*, 0)) (after Shibata et al. 2015; derived here)", "number_density",
        False, uniform, (uniform,), _virtual_number_density, _exact_number_density,
        "The completed number density of the surface rows of the liquid below a plane: n0 on the lattice (the "
        "flat-surface void V_flat is exactly what a top-row particle lacks; rows short of less get their "
        "deficit). On perturbed lattices the error is that of the flat-surface estimate.", _virtual_surface_rows),
)


def operator(name: str) -> Operator:
    for candidate in OPERATORS:
        if candidate.name == name:
            return candidate
    raise KeyError(f"no operator {name!r}; known: {', '.join(o.name for o in OPERATORS)}")


def relative_errors(discrete: np.ndarray, exact: np.ndarray) -> tuple[float, float]:
    """Relative L2 and L-infinity errors over the given particles; vectors use the Euclidean norm
    per particle."""
    diff = np.abs(discrete - exact) if discrete.ndim == 1 else np.linalg.norm(discrete - exact, axis=1)
    size = np.abs(exact) if exact.ndim == 1 else np.linalg.norm(exact, axis=1)
    return float(np.sqrt((diff**2).sum() / (size**2).sum())), float(diff.max() / size.max())


def consistency_ratio(discrete: np.ndarray, exact: np.ndarray) -> tuple[float, float]:
    """The least-squares factor c with discrete ~ c exact, and the relative residual
    |discrete - c exact| / |exact| that no scalar factor explains (an anisotropic error)."""
    ratio = float((discrete * exact).sum() / (exact * exact).sum())
    residual = float(np.sqrt(((discrete - ratio * exact) ** 2).sum() / (exact * exact).sum()))
    return ratio, residual
