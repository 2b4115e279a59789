"""Method options, one per concern, and the named presets (DESIGN §3).

Code branches on the options, never on a preset name. Every numerical parameter lives here with
its default and the source of that default; an invalid value or combination is refused when the
object is built, with a message that names the field and the allowed values.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

#: allowed values of each per-concern option
CHOICES: dict[str, tuple[str, ...]] = {
    # standard: Eqs. 4-5 with p-hat the neighbourhood minimum (Koshizuka et al. 1998);
    # cmps: Eq. 14 as printed (Khayyer & Gotoh 2008); cmps-corrected: Eq. 14 without its p-hat
    # terms, which cancel the gradient of a linear pressure (V&V finding, see mpsval.vv); difference:
    # Eq. 4 with p-hat_i = p_i, f_ij = p_j - p_i (first-order consistent; issue 12)
    "gradient": ("standard", "cmps", "cmps-corrected", "difference"),
    # none: the factor Ds/n0 of the gradient as printed. gc: Ds/n0 replaced by the corrective matrix
    # C_i = [sum_j w_ij r_ij (x) r_ij / r_ij^2]^-1 over the gradient's neighbours (Khayyer & Gotoh
    # 2011); with gradient = difference exact for linear p on any distribution. The other forms
    # keep an error C_i sum_j (f_ij - (p_j - p_i)) w_ij r_ij/r_ij^2 on irregular particles, and GC
    # breaks the antisymmetry of the CMPS pair forces (mpsval.vv.conservation measures both)
    "gradient_correction": ("none", "gc"),
    # laplacian: nu times Eq. 6 on the velocity; sbv: Eqs. 15-18 as printed; sbv-normalised: with
    # the true sign of grad w and the lattice normalisation (V&V finding, see mpsval.vv)
    "viscosity": ("laplacian", "sbv", "sbv-normalised"),
    # density: Eq. 10. hs: Eq. 26 as printed, rho/(n0 dt) Dn/Dt. hs-corrected: Eq. 26 with the sign
    # that makes it the linearisation of Eq. 10, -rho/(n0 dt) Dn/Dt (see ppe_source_sign below).
    # hs-normalised: hs-corrected with Dn/Dt scaled so that it equals -n0 div u on the lattice
    # (Eq. 25 overestimates it by (re/dim) sum 1/r / n0 = 1.42 at re = 2.1 l0 in 2-D).
    "ppe_source": ("density", "hs", "hs-corrected", "hs-normalised"),
    # the speed of the Courant limit. free-fall: the larger of the fastest particle and sqrt(2 |g| H)
    # from the first step. flow: the fastest particle alone, with a start-up rule: the first step is
    # free-fall's and each later dt is at most DT_GROWTH times the one before (issue 15)
    "time_step_speed": ("free-fall", "flow"),
    # the PPE Laplacian (matrix and Neumann wall term; the viscous term stays Eq. 6): standard:
    # Eq. 6. hl: the higher-order Laplacian of Khayyer & Gotoh (2010) as published, pair weights
    # (5 - D) re/(n0 r^3). hl-normalised: the same pair weights re/r^3 with the constant
    # 2D/(re sum_lattice 1/r) that makes it exact for quadratics on the lattice (see MethodOptions)
    "laplacian": ("standard", "hl", "hl-normalised"),
    # number-density: n* < beta n0 (Koshizuka & Oka 1996, as in Gotoh & Khayyer 2008).
    # number-density-and-count: n* < beta n0 and N_i < free_surface_count_ratio N0, N_i the number
    # of neighbours within re_n and N0 that of the reference lattice (Tanaka & Masunaga 2010):
    # a sheared interior particle keeps its neighbours while its number density dips below beta n0.
    # number-density-and-asymmetry: n* < beta n0 and |F_i| > free_surface_asymmetry_ratio |F_flat|,
    # F_i = (1/n0) sum_j w_ij (r_j - r_i)/r_ij within re_n and F_flat its value on a flat surface of
    # the reference lattice (particle-distribution criterion after Khayyer, Gotoh & Shao 2009):
    # a sheared interior particle keeps a centrally symmetric neighbourhood, F_i = 0
    "free_surface": ("number-density", "number-density-and-count", "number-density-and-asymmetry"),
    # none; lind: after the correction step fluid particles move by dr = -A l0 |u| dt grad C
    # (Lind et al. 2012), grad C the concentration gradient Ds/n0 sum_j w_ij r_ij/r_ij^2, with the
    # component along the surface normal -grad C/|grad C| removed at free-surface particles and
    # |dr| capped at shifting_max_over_l0 l0 (see Simulation.shift)
    "shifting": ("none", "lind"),
    # ppe: wall particles are PPE unknowns and dummy particles take no part in the gradient (the
    # paper's codes). neumann: walls and dummies leave the PPE; each solid neighbour j of a fluid
    # row contributes the known difference p_j - p_i = rho g.(r_j - r_i) (dp/dn = rho g.n at a fixed
    # wall; g - a_j in place of g at a wall accelerating with a_j), and after the solve every solid
    # particle gets the w-weighted hydrostatic extrapolation of its fluid neighbours' pressure
    # (within re_lap) and joins the pressure gradient (issue-12 diagnosis: removes the +12-16 % bias
    # of the wall particle nearest a gauge)
    "wall_pressure": ("ppe", "neumann"),
    # none; ecs: the error-compensating source of Khayyer & Gotoh (2011) added to a higher-order
    # source, s rho/(n0 dt) [|e| Dn/Dt + |Dn/Dt| e] with e = (n - n0)/n0 and Dn/Dt at the start of
    # the step (mpsval.kernels.compiled.error_compensating_source derives its sign)
    "error_compensation": ("none", "ecs"),
    # none; space-potential: the void in the support of the particles at a free surface is filled
    # with particles of the atmosphere at p = 0 for the pressure gradient (after Tsuruta et al.
    # 2015; the form is derived here, see MethodOptions and mps_free_surface_stabilisation).
    # virtual-particles: the free-surface fluid particles become PPE unknowns and p = 0 is put on
    # virtual particles filling the void of their support, in the PPE matrix, the density-error
    # source and the gradient (after Shibata et al. 2015; derived here, see MethodOptions and
    # mps_virtual_surface)
    "free_surface_stabilisation": ("none", "space-potential", "virtual-particles"),
    "ppe_solver": ("direct", "cg", "amg"),
    # the smoother of the fine level of the amg V-cycle (mpsval.method.ppe.VCycle)
    "ppe_smoother": ("gauss-seidel", "l1-jacobi"),
}


#: the values of ppe_source whose source is s rho/(n0 dt) Dn/Dt (Eq. 26 and its variants)
HIGHER_ORDER_SOURCES = ("hs", "hs-corrected", "hs-normalised")


def ppe_source_sign(ppe_source: str) -> float:
    """Sign s of the higher-order source s * rho/(n0 dt) Dn/Dt.

    Eq. 10 follows from Eq. 23 with the correction-step rate (n0 - n*)/dt, which is minus the rate
    that the predicted velocity u* imposes (n* - n_k = dt Dn/Dt|u*, n_k = n0). Eq. 26 substitutes
    the u* rate of Eqs. 24-25 for it unchanged, which reverses the sign: a compressed region
    (Dn/Dt > 0) then gets negative pressure. 'hs' keeps the printed sign; 'hs-corrected' uses -1,
    consistent with Eq. 10.
    """
    return {"hs": 1.0, "hs-corrected": -1.0, "hs-normalised": -1.0}[ppe_source]


# The CMPS presets use the corrected forms where the printed ones fail the V&V: Eq. 14 gives no
# gradient for a linear pressure (so a hydrostatic column falls through), Eq. 18 gives the viscous
# term the wrong sign (an anti-diffusion), and the printed Eq. 26 drives compressed fluid to
# suction (see ppe_source_sign). The printed forms stay available as option values
# (gradient = cmps, viscosity = sbv, ppe_source = hs).
# cmps-hs uses the lattice-normalised, sign-corrected Dn/Dt (the printed Eq. 25 overestimates
# the divergence by 1.42, which together with the operators' gain lets the projection overshoot)
# and a density-error weight of 0.2: with Eq. 26 alone the number density drifts, interior
# particles fall below beta n0 and become free-surface particles (measured in the hydrostatic
# tank: a particle leaves it within 0.85 s at weight 0.05, none at 0.2).
#: the preset issue 12 adds, named for what it contains
NEW_PRESET = "cmps-hs-hl-wc-asym-vp-shift"
#: time_step_speed = flow: the most a step may lengthen dt, so that the flow's own limits take over
#: gradually from the free-fall step the run starts with
DT_GROWTH = 1.05
PRESETS: dict[str, dict[str, object]] = {
    "mps": {"gradient": "standard", "viscosity": "laplacian", "ppe_source": "density"},
    "cmps": {"gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "density"},
    "cmps-sbv": {"gradient": "cmps-corrected", "viscosity": "sbv-normalised", "ppe_source": "density"},
    "cmps-hs": {"gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "hs-normalised",
                "density_error_weight": 0.2},
    # cmps-hs with the lattice-normalised higher-order Laplacian (hl), weak compressibility (wc),
    # the particle-distribution free surface (asym), virtual surface particles (vp) and Lind
    # shifting (shift), and no collision model: the combination the issue-12 diagnosis chose on
    # the still tank and the elliptic drop only (see MethodOptions)
    NEW_PRESET: {"gradient": "cmps-corrected", "viscosity": "laplacian", "ppe_source": "hs-normalised",
                 "laplacian": "hl-normalised", "density_error_weight": 0.1, "compressibility": 1.0e-6,
                 "free_surface": "number-density-and-asymmetry", "free_surface_stabilisation": "virtual-particles",
                 "shifting": "lind", "collision": False},
}


class OptionError(ValueError):
    """An option value or combination that the solver refuses."""


@dataclass(frozen=True)
class MethodOptions:
    """Everything that selects and tunes the method. Defaults and their sources:

    - re_n_over_l0 = 2.1, re_lap_over_l0 = 4.0: Koshizuka & Oka (1996), 2-D.
    - beta = 0.97: free-surface threshold n* < beta n0, Koshizuka & Oka (1996).
    - courant = 0.2: dt <= courant * l0 / max(max|u|, sqrt(2 |g| H)), a common choice for MPS (the
      paper gives none); H is the initial fluid height, so that a flow released from rest does
      not start with a step too long for the speed it soon reaches.
    - dt_max = 1e-3 s: an upper bound while the fluid is at rest.
    - time_step_speed = "free-fall" (see CHOICES); acceleration_number = 0 (off): with C_a > 0, also
      dt <= C_a sqrt(l0 / max|a|) over the fluid accelerations of the step before (the force
      criterion of SPH codes, Monaghan 1992). benchmarks/time_step.py measured the candidates on the
      dam breaks against each metric's noise (reports/bench/time_step_summary.csv) and kept these
      defaults: every longer step moved the new preset's sensor-1 step noise out of its noise band,
      and flow without an acceleration limit let the cmps-hs pressures run away.
    - viscous_number = 0.125: dt <= viscous_number * l0^2 / nu, the explicit-diffusion limit of
      the prediction step (Eq. 20) in 2-D with margin.
    - ppe_solver = "amg" (CG preconditioned by one smoothed-aggregation V-cycle whose hierarchy is
      kept across steps, ppe.HierarchyCache): chosen as the fastest solve on the dam break at
      dx = 5 mm (``make bench``: reports/bench/dam_break.csv, column ``ppe_solve`` per ``solver``)
      and the one whose iterations stay flat as the particle count grows (reports/bench/
      scaling.csv, column ``iterations`` against ``n``).
    - ppe_smoother = "gauss-seidel": pyamg's Gauss-Seidel on every level of the V-cycle, as the
      preconditioner was measured with; "l1-jacobi" smooths the fine level with the threaded l1-Jacobi
      kernel of mps_sparse instead (issue 15; its cost against Gauss-Seidel: benchmarks/compare.py).
    - ppe_tolerance = 1e-6 (relative residual of the iterative solvers): the solver error it
      leaves must stay far below the pressure noise of the method; tests/test_ppe.py bounds it by
      1e-4 rho g H against the direct solution on the dam break.
    - clip_negative_pressure = True: negative pressures set to zero after the solve, as standard
      MPS codes do, so that the free surface does not pull fluid.
    - collision = True; collision_distance_over_l0 = 0.8, restitution = 0.2: the collision model
      of the original MPS codes (Koshizuka & Oka 1996 family). Not part of Gotoh & Khayyer (2008);
      on by default because without it the higher-order sources (hs-corrected, hs-normalised)
      lose a particle from the hydrostatic tank of the tests within 0.32-0.36 s (measured). 0.8 l0
      rather than the 0.5 l0 of many codes: with 0.5 the cmps-hs dam break at dx = 10 mm threw a
      particle out of the domain at t = 0.11 s; with 0.8 it runs to 0.5 s (and at dx = 5 mm to
      0.6 s) with none lost, and the hydrostatic tank stays within 2.3 % for every preset.
    - density_relaxation = 0.2: gamma in gamma rho/dt^2 (n0 - n*)/n0. Eq. 10 is gamma = 1; with it
      the hydrostatic tank of the test suite blows up within 0.4 s (measured), because the density
      correction of one step overshoots by the ratio of the operators' lattice sums (up to 1.4 for
      re = 2.1 / 4.0 l0) and a two-step oscillation grows once that gain exceeds 4/3. 0.2 is the
      relaxation commonly used in MPS codes for this reason.
    - density_error_weight = 0.0: weight of an Eq. 10 density-error term added to a higher-order
      source (a mixed source that stops the number density from drifting; 0 = Eq. 26 alone).
    - compressibility = 0.45e-9 1/Pa (water): the PPE becomes lap p - rho alpha/dt^2 p = source
      (weakly compressible fluid, n/n0 - 1 = alpha p); it also keeps a fully confined fluid solvable.
      Allowed up to 1e-5 1/Pa: the sound speed c = 1/sqrt(rho alpha) is then 10 m/s, about ten
      times the speeds of the dam breaks here (sqrt(2 g H) = 2.4 m/s at H = 0.3 m), the usual
      limit of weak compressibility. 1e-6 (c = 32 m/s) is the value of cmps-hs-hl-wc-asym-vp-shift.
    - free_surface = "number-density"; free_surface_count_ratio = 0.85: the neighbour-count
      criterion N_i < 0.85 N0 of Tanaka & Masunaga (2010) (N0 = 12 within 2.1 l0 in 2-D, so a
      particle with 11 neighbours is supported, one with 10 or fewer is not); used only with
      free_surface = "number-density-and-count".
    - shifting = "none"; shifting_coefficient = 2.0: A in dr = -A l0 |u| dt grad C, the value of
      Lind et al. (2012) (who report A between 1 and 6 working); shifting_max_over_l0 = 0.2: the
      cap |dr| <= 0.2 l0 of the same paper, so that one step never moves a particle far from the
      position the pressure was solved for. Velocities are not corrected for the shift (Lind et al.
      interpolate them by a Taylor expansion): the shift is at most A l0 |u| dt |grad C|, a small
      fraction of the step's own displacement |u| dt wherever the lattice is nearly regular, and the
      velocity error it leaves, |dr| |grad u|, is below the error of the operators themselves.
    - gradient_correction = "none"; gradient_correction_eigenvalue_ratio = 0.2: with "gc", M_i =
      sum_j w_ij r_ij (x) r_ij / r_ij^2 falls back to its lattice value (n0/Ds) I (the uncorrected
      gradient) where its smallest eigenvalue is not above 0.2 times its largest. On the square
      lattice the ratio is 1 inside, 0.59-0.67 at a flat free surface, 0.53-0.70 at a convex corner,
      0.43-0.57 in a sheet two particles thick and 0 on a line of particles (re = 2.1-4 l0, lattice
      sums). 0.2 lies between, with room for disorder: with a +-0.2 l0 jitter every particle of the
      top row of a two-row sheet or of a block keeps its correction and every particle of a single
      row falls back (tests/test_gradient_correction.py::test_the_default_ratio_separates_lines_from_sheets),
      so a jet one particle thick or a splash pair gets the uncorrected gradient, and the inverse
      never amplifies the stencil's error along its weak direction more than 5 times that along its
      strong one. Allowed 0.01-0.9.
    - laplacian = "standard": the Eq. 6 Laplacian in the PPE, as in Gotoh & Khayyer (2008). "hl" and
      "hl-normalised" replace it in the PPE only, in its matrix and in the Neumann wall term
      (wall_pressure = neumann), which takes the matrix's pair weights so that a hydrostatic field
      still satisfies the fluid rows exactly; the viscous term (viscosity = laplacian) stays Eq. 6.
      "hl" is the higher-order Laplacian of Khayyer & Gotoh (2010), the divergence of the kernel
      gradient, 1/n0 sum_j (p_j - p_i) (d2w/dr2 + (D - 3)/r dw/dr), i.e. (5 - D) re/(n0 r_ij^3) per
      pair for w = re/r - 1 (fortran/mps_laplacian_hl.f90 derives it and states the 3-D form's
      source). As published it is not consistent: on the reference lattice it overestimates the
      Laplacian of a quadratic by (5 - D) re sum_lattice 1/r / (2D n0), which tends to (5 - D)/2 as
      re/l0 grows (1.5 in 2-D); the V&V archive records the ratio at each re/l0 (/convergence,
      consistency_check "laplacian_hl:quadratic"). "hl-normalised" (a variant) uses the constant
      2D/(re sum_lattice 1/r) instead, exact for quadratics on the lattice. Unlike w, re/r^3 does not
      vanish at r = re: a neighbour entering the support adds a finite weight at once.
      hl-normalised is in cmps-hs-hl-wc-asym-vp-shift; hl is in no preset.
    - wall_pressure = "ppe": the paper's wall treatment; "neumann" (see CHOICES) is not part of any
      preset yet: on the still tank it brings the wall particle nearest the gauge within 2 %, but
      it was measured on the dam breaks only part-way (issue 12 diagnosis).
    - error_compensation = "none": "ecs" adds the error-compensating source of Khayyer & Gotoh
      (2011, J. Comput. Phys. 230, 3093-3118), s rho/(n0 dt) [|e| Dn/Dt + |Dn/Dt| e] with
      e = (n - n0)/n0 and Dn/Dt (the kernel of the chosen ppe_source) at the start of the step,
      s = ppe_source_sign (mpsval.kernels.compiled.error_compensating_source derives the sign).
      Its coefficients |e| and |dt Dn/Dt / n0| come from the state and vanish at rest, so it has
      no weight to tune, unlike density_error_weight (whose term scales as 1/dt^2). Allowed only
      with a higher-order ppe_source (hs, hs-corrected, hs-normalised). It may be combined with
      density_error_weight: the source is then the sum of the higher-order term, the fixed-weight
      Eq. 10 term at n* and the ECS. In no preset yet.
    - free_surface_asymmetry_ratio = 0.5, allowed 0.01-1: with free_surface =
      "number-density-and-asymmetry" a particle with n* < beta n0 is a free-surface particle only
      if |F_i| > 0.5 |F_flat| (or it has no neighbour within re_n), F_i = (1/n0) sum_j w_ij
      (r_j - r_i)/r_ij within re_n and |F_flat| the lattice sum of a particle on a flat surface
      (mpsval.kernels.compiled.lattice_surface_asymmetry; 0.281 in 2-D at re_n = 2.1 l0). The
      criterion is that of Khayyer, Gotoh & Shao (2009, Applied Ocean Research 31, 111-131),
      whose paper was not available here; the public MPS code checked (MPS-Basic, which cites it)
      tests the unweighted sum of r_j - r_i per component against a length in units of l0.
      Normalising by the flat-surface value makes one ratio serve every re and dim. The default
      is half of it, halfway between the two reference states: any centrally symmetric
      neighbourhood (a sheared or stretched lattice) gives 0, a flat surface 1, a convex corner
      or a 45-degree staircase surface of the lattice 1.15 (re_n = 2.1 l0); a particle at a
      concave (270-degree) corner of the fluid gives 0.26 and stays in the PPE. Above 1 the flat
      surface itself would no longer be flagged.
    - free_surface_stabilisation = "none"; "space-potential" is in no preset. Source: the space
      potential particles of Tsuruta, Khayyer & Gotoh (2015, Int. J. Comput. Fluid Dyn. 29). Their
      formulas are not available here; public MPS codes that implement them put, beside each
      particle short of a full neighbourhood, a particle of the atmosphere at p = 0 that enters the
      pressure gradient (and, in those codes, the PPE). This option uses a form derived here, in
      the pressure gradient only: every gradient form sums a pair factor f(p_i, p_j) times
      e_ij = w_ij r_ij/r_ij^2 over the neighbours within re_n (standard: p_j - p-hat_i; cmps:
      (p_i + p_j) - (p-hat_i + p-hat_j); cmps-corrected: p_i + p_j). Near a free surface part of the
      support is empty; filled with particles at the atmospheric pressure p_s = 0 it would add the
      factor f(p_i, p_s) times their kernel sum, which on a complete, point-symmetric support is
      -d_i, d_i = sum over the present j of e_ij. So the gradient gets (D/n0) f(p_i, p_s) (-d_i) with
      p-hat_s = p_s (Eq. 5's minimum counts the particle's own pressure, and no pressure beside the
      atmosphere is below it once negative pressure is clipped): cmps-corrected (p_i + p_s)(-d_i), which removes the outward push
      (D/(rho n0)) p_i d_i that the p_i + p_j form gives a particle beside the surface from the
      support deficit alone; standard (p_s - p-hat_i)(-d_i), zero while a neighbour sits at p_s
      (p-hat already did the atmosphere's work); cmps (p_i + p_s) - (p-hat_i + p_s) = p_i - p-hat_i
      times -d_i, plus the lowering of each receiving neighbour's p-hat_j to min(p-hat_j, p_s) in
      its pairs (zero while each receiver has a neighbour at p_s). The particles that get
      it are the free-surface particles (for them the factor is zero in cmps-corrected and non-zero
      in the others only if a neighbour is below p_s) and the PPE unknowns with a free-surface
      neighbour within re_n: the first interior layer, whose support reaches into the void. An
      interior particle of a disordered bulk has d_i /= 0 from disorder, not from a void, and gets
      nothing (that part of d_i is CMPS's repulsion). Exact identity (tests/test_space_potential.py,
      the registry's space_potential_* checks): the gradient of a cloud cut at a plane plus the
      term equals the gradient with the particles above the plane present at p_s, wherever the
      full support is point-symmetric. Caveats: d_i does not tell a void from the dummy particles
      that wall_pressure = ppe leaves out of the gradient, so a receiver beside a wall has that
      deficit filled at p_s too; on a disordered support the void's kernel sum is -d_i only
      approximately.
    - free_surface_stabilisation = "virtual-particles" is in cmps-hs-hl-wc-asym-vp-shift. Source: the virtual surface
      particles of Shibata, Masaie, Kondo, Murotani & Koshizuka (2015, Comput. Part. Mech. 2,
      91-108), whose abstract (all of it that was available here) says that the free-surface
      condition of the PPE is put on virtual particles assumed over the surface, at a known
      pressure. The form is derived here (fortran/mps_virtual_surface.f90). Why: with p = 0 on the
      free-surface particles two of them that close in feel no repulsion in any gradient form (the
      cmps pair factor p_i + p_j is 0) until n* > beta n0 turns them into unknowns with a pressure
      spike that ejects them (issue 12 diagnosis: the still tank without the collision model). The
      fluid particles that the free_surface criterion flags (wall particles keep p = 0) become PPE
      unknowns, "surface rows", and the void of a surface row's support is filled with
      virtual particles at p = 0 on the reference lattice:
      * PPE matrix: their pair weight sum is the deficit of the row's own sum against the lattice,
        W_void,i = max(S - sum_j f_ij, 0) over every neighbour within re_lap (fluid, wall, dummy),
        f the matrix's pair weight and S its lattice sum (w and n0 for laplacian = standard; re/r^3
        and its lattice sum re sum 1/r^3 for hl and hl-normalised). The row c sum_j f_ij (p_j - p_i)
        + c W_void,i (0 - p_i) = source gets -c W_void,i on its diagonal and nothing on its
        right-hand side (a diagonal update of the assembled matrix, Simulation.ppe_matrix).
      * Source: the density-error terms (Eq. 10 through density_relaxation, the density_error_weight
        term of the higher-order sources, the n of ECS) see n*_i + V_i at the surface rows, V_i the
        number density of the virtual particles within re_n, estimated by the flat-surface value
        V_flat (the lattice points above a particle of a flat lattice surface,
        fk.lattice_surface_void_density: 2.12 = 0.32 n0 in 2-D at re_n = 2.1 l0) but no larger than
        the particle's deficit: V_i = min(V_flat, max(n0 - n*_i, 0)) (fk.virtual_number_density). A
        particle on a flat lattice surface has no density error. V_flat alone, the first form tried,
        was unstable in the still tank (particles left it within 0.1 s, cmps at dx = H/10 and H/20):
        the n* < beta n0 criterion also flags particles whose deficit is far below V_flat (the first
        layer of a disordered surface, a surface particle beside a wall that rises above the water),
        and V_flat made each of them look compressed by V_flat - (n0 - n*_i), tens of rho g l0 of
        pressure. With the bound a surface particle gets a positive source only once it is
        compressed beyond n0 (on a flat 2-D lattice surface, re_n = 2.1 l0, when a neighbour that
        left its lattice point is closer than 0.498 l0); between, the rise of its pressure as a pair
        closes in comes from the matrix (the pair's weights grow, its void shrinks). What the
        estimate gets wrong: where the void is larger than V_flat (a convex corner, a thin sheet or
        jet, an isolated particle) the completed density stays below n0 and the source is negative
        (suction), which clip_negative_pressure removes; a compression smaller than the deficit's
        shortfall below V_flat is not seen. The Dn/Dt term is unchanged. ECS completes n_k in the
        same way at the surface rows of the predicted positions.
      * Gradient: the virtual particles at p = 0 enter the pressure gradient through the
        space-potential term above (p_s = 0), for the flagged particles and the unknowns with one
        within re_n, picked from the criterion's roles before the surface rows become unknowns.
      At rest the surface particles carry a small positive pressure instead of 0, about rho g (H - z)
      = rho g l0/2: a surface row of the lattice whose neighbours were hydrostatic would carry
      (1/n0) sum_void w |p_ext| more, p_ext the negative hydrostatic extrapolation that the virtual
      particles at 0 replace (rho g l0 (1/n0) sum_void w (k - 1/2), k the height above the row in l0:
      0.35 rho g l0 in 2-D at re_lap = 4 l0); the coupled solve and the motion leave the still tank's
      top row within that offset of rho g (H - z) (tests/test_virtual_surface.py). Negative pressures are
      clipped after the solve as before.

    Presets and the stabilisers each still needs (issue 12; measured by benchmarks/pressure.py on
    the still tank and the elliptic drop, reports/bench/pressure_<case>.csv):
    - mps, cmps, cmps-sbv, cmps-hs keep the collision model: their free-surface particles carry
      p = 0, so two of them closing in feel no repulsion in any gradient form (the CMPS pair factor
      p_i + p_j is 0, the standard one p_j - p-hat_i too); they approach until n* > beta n0, leave
      the free surface and get a pressure spike that ejects them (seen in the still tank: a
      surface pair at 0.46 l0 left at 1.3 m/s). The collision model stops the approach.
      density_relaxation 0.2 damps the Eq. 10 presets' two-step oscillation; the density-error
      weight 0.2 of cmps-hs stops its number density from drifting (Eq. 26 alone lets interior
      particles fall below beta n0).
    - cmps-hs-hl-wc-asym-vp-shift = cmps-hs + laplacian hl-normalised + compressibility 1e-6 +
      free_surface number-density-and-asymmetry + free_surface_stabilisation virtual-particles +
      shifting lind + density_error_weight 0.1, collision model off. Each part, from the
      one-factor runs: the compressibility damps the projection's over-correction (a linearised
      one-step gain up to 1.42, rectified by the clipping of negative pressure; the still tank's
      gauge noise falls by about 4000); virtual particles put the free-surface condition beyond
      the surface particles, which then carry a small pressure that rises as a pair closes in,
      and that is what lets the run go without the collision model (the tank and the drop fail
      without both); the asymmetry criterion keeps sheared and stretched interior particles in
      the PPE (the drop's spurious free surface 2 % -> 0.6 %); shifting keeps the drop's area
      (7-9 % growth without it in the one-factor runs); the consistent HL Laplacian, the PPE partner of the source's re/r^3
      kernel, lowers the tank's field error (4.2 % -> 3.2 %). The density-error weight is 0.1
      rather than 0.2 (tank field error 3.4 % -> 2.4 %, rms speed lower; 0.05, with the collision model, let the
      tank's wall-nearest error fall to -6 %). Only operators that pass the verification were allowed:
      the published HL constant gave the tank a lower field error still, but it overestimates the
      Laplacian 1.68-2.13 times and was not used.
    - neighbour_skin_over_l0 = 0.5: extra radius of the neighbour list so that one list serves
      several steps (rebuilt when a particle moved half the skin); operators cut at their own re,
      so results do not depend on it.
    """

    gradient: str = "cmps-corrected"
    viscosity: str = "laplacian"
    ppe_source: str = "density"
    laplacian: str = "standard"
    re_n_over_l0: float = 2.1
    re_lap_over_l0: float = 4.0
    beta: float = 0.97
    courant: float = 0.2
    dt_max: float = 1.0e-3
    time_step_speed: str = "free-fall"
    acceleration_number: float = 0.0
    viscous_number: float = 0.125
    ppe_solver: str = "amg"
    ppe_smoother: str = "gauss-seidel"
    ppe_tolerance: float = 1.0e-6
    ppe_max_iterations: int = 2000
    clip_negative_pressure: bool = True
    collision: bool = True
    collision_distance_over_l0: float = 0.8
    restitution: float = 0.2
    neighbour_skin_over_l0: float = 0.5
    density_relaxation: float = 0.2
    density_error_weight: float = 0.0
    compressibility: float = 0.45e-9
    free_surface: str = "number-density"
    free_surface_count_ratio: float = 0.85
    shifting: str = "none"
    shifting_coefficient: float = 2.0
    shifting_max_over_l0: float = 0.2
    wall_pressure: str = "ppe"
    error_compensation: str = "none"
    free_surface_asymmetry_ratio: float = 0.5
    free_surface_stabilisation: str = "none"
    gradient_correction: str = "none"
    gradient_correction_eigenvalue_ratio: float = 0.2

    def __post_init__(self):
        for name, allowed in CHOICES.items():
            value = getattr(self, name)
            if value not in allowed:
                raise OptionError(f"{name} = {value!r} is not allowed; choose one of {', '.join(allowed)}")
        ranges = {
            "re_n_over_l0": (1.0, 6.0), "re_lap_over_l0": (1.0, 6.0), "beta": (0.5, 1.0),
            "courant": (1e-4, 1.0), "dt_max": (1e-9, 1.0), "acceleration_number": (0.0, 1.0),
            "viscous_number": (1e-4, 0.25),
            "ppe_tolerance": (1e-15, 1e-2), "collision_distance_over_l0": (0.0, 1.0),
            "restitution": (0.0, 1.0), "neighbour_skin_over_l0": (0.0, 2.0),
            "density_relaxation": (0.01, 1.0), "density_error_weight": (0.0, 1.0),
            "compressibility": (0.0, 1e-5), "free_surface_count_ratio": (0.01, 1.0),
            "free_surface_asymmetry_ratio": (0.01, 1.0),
            "shifting_coefficient": (0.0, 10.0), "shifting_max_over_l0": (0.0, 0.5),
            "gradient_correction_eigenvalue_ratio": (0.01, 0.9),
        }
        for name, (low, high) in ranges.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise OptionError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value) or not low <= value <= high:
                raise OptionError(f"{name} = {value!r} is out of range; allowed {low} <= {name} <= {high}")
        if not isinstance(self.ppe_max_iterations, int) or isinstance(self.ppe_max_iterations, bool) \
                or not 1 <= self.ppe_max_iterations <= 10**6:
            raise OptionError(f"ppe_max_iterations = {self.ppe_max_iterations!r} must be an integer in 1..1000000")
        for name in ("clip_negative_pressure", "collision"):
            if not isinstance(getattr(self, name), bool):
                raise OptionError(f"{name} must be true or false, got {getattr(self, name)!r}")
        if self.ppe_source == "density" and self.density_error_weight != 0.0:
            raise OptionError("density_error_weight adds the Eq. 10 density error to a higher-order source; "
                              "with ppe_source = 'density' it must be 0 (use density_relaxation instead)")
        if self.error_compensation == "ecs" and self.ppe_source not in HIGHER_ORDER_SOURCES:
            raise OptionError(f"error_compensation = 'ecs' compensates the error of a higher-order source; with "
                              f"ppe_source = {self.ppe_source!r} it is not allowed (choose ppe_source = "
                              f"{', '.join(HIGHER_ORDER_SOURCES)}, or error_compensation = 'none')")

    @property
    def re_max_over_l0(self) -> float:
        return max(self.re_n_over_l0, self.re_lap_over_l0)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def preset_name(self) -> str | None:
        """The preset these options match in every setting the preset fixes, if any; of several
        (cmps-hs-hl-wc-asym-vp-shift fixes everything cmps-hs does and more), the one fixing most."""
        matches = [(len(choice), name) for name, choice in PRESETS.items()
                   if all(getattr(self, key) == value for key, value in choice.items())]
        return max(matches)[1] if matches else None


def method_options(method: str | MethodOptions = "cmps-hs", overrides: Mapping[str, Any] | None = None) -> MethodOptions:
    """Options from a preset name (or existing options) with per-field overrides."""
    if isinstance(method, MethodOptions):
        base = method
    else:
        if method not in PRESETS:
            raise OptionError(f"method = {method!r} is not a preset; choose one of {', '.join(PRESETS)}")
        base = MethodOptions(**PRESETS[method])
    overrides = dict(overrides or {})
    unknown = sorted(set(overrides) - {f.name for f in dataclasses.fields(MethodOptions)})
    if unknown:
        allowed = ", ".join(f.name for f in dataclasses.fields(MethodOptions))
        raise OptionError(f"unknown option(s) {', '.join(unknown)}; allowed: {allowed}")
    return dataclasses.replace(base, **overrides)
