"""The semi-implicit MPS time step (Gotoh & Khayyer 2008, Sec. 4) and the simulate() API.

One step: prediction u* = u + dt (g + viscous term), r* = r + dt u* (Eq. 20); number density n*
(Eq. 8); free-surface particles n* < beta n0 get p = 0; PPE with the source of Eq. 10 or Eq. 26,
assembled by the Fortran kernel (the Laplacian of Eq. 6, or with ``laplacian = hl`` /
``hl-normalised`` the higher-order Laplacian of Khayyer & Gotoh 2010; the viscous term of the
prediction does not change with it: viscosity = laplacian stays Eq. 6) and solved with scipy; correction u = u* - dt/rho grad p
(Eq. 4 or Eq. 14; Eq. 21) and r = r* + dt (u - u*). With ``shifting = lind`` the fluid particles
are then shifted down the concentration gradient (Lind et al. 2012; Simulation.shift); with
``free_surface = number-density-and-count`` a particle is free surface only if it has also lost
neighbours (Tanaka & Masunaga 2010), with ``number-density-and-asymmetry`` only if its neighbours
also lie to one side of it (after Khayyer, Gotoh & Shao 2009; Simulation.roles). With
``error_compensation = ecs`` the higher-order source gets the error-compensating source of
Khayyer & Gotoh (2011) from the state at the start of the step (Simulation.error_compensation).
With ``free_surface_stabilisation = space-potential`` the correction's gradient gets the term of
the atmosphere beside the free surface (after Tsuruta et al. 2015; Simulation.pressure_gradient).
With ``virtual-particles`` the free-surface fluid particles are PPE unknowns and the void of their
support holds virtual particles at p = 0: in the matrix diagonal, in the density-error source and,
through the same term, in the gradient (after Shibata et al. 2015; Simulation.surface_rows).
With ``gradient_correction = gc`` the gradient's factor Ds/n0 becomes the corrective matrix of
Khayyer & Gotoh (2011), computed once per step at the predicted positions
(Simulation.pressure_gradient).

Only fluid particles move by the method. Wall particles take part in the PPE and the pressure
gradient; dummy particles only complete the number density (and the velocity Laplacian). Solids
are fixed (u = 0) except those of a wall block with a prescribed motion (mpsval.cases.motion):
each step places them at r0 + d(t + dt) with velocity d'(t + dt) right after the prediction, so
that the collision model, the number density, the PPE source (Dn/Dt with their velocity) and the
correction see the wall where and how fast it is at the end of the step; the viscous term of the
prediction uses their velocity at t, like the fluid's. With wall_pressure = neumann the known wall
difference of a moving block's particle uses g - d''(t + dt) (MovingWalls.effective_gravity).
"""

from __future__ import annotations

import time as wallclock
from dataclasses import dataclass, field

import numpy as np

from mpsval.cases import ON_LEAVE, Case, build, moving_walls
from mpsval.cases.geometry import Particles, wall_layers
from mpsval.kernels import compiled as fk
from mpsval.kernels.constants import KIND_FLUID, ROLE_DIRICHLET, ROLE_EXCLUDED, ROLE_UNKNOWN
from mpsval.method import ppe
from mpsval.method.moving_walls import MovingWalls
from mpsval.method.neighbours import NeighbourCache
from mpsval.method.options import DT_GROWTH, MethodOptions, OptionError, method_options, ppe_source_sign
from mpsval.method.probes import ProbeSet

#: kernel of each value of the gradient option
GRADIENT_KERNELS = {"standard": "gradient_standard", "cmps": "gradient_cmps", "cmps-corrected": "gradient_cmps_corrected",
                    "difference": "gradient_difference"}


class SimulationError(RuntimeError):
    """The run cannot continue (NaN, particles leaving the domain, PPE failure)."""

    def __init__(self, message: str, step: int, time: float):
        self.step = step
        self.time = time
        super().__init__(f"step {step}, t = {time:.6g} s: {message}")


@dataclass
class StepStats:
    step: int
    time: float
    dt: float
    ppe_iterations: int
    ppe_residual: float
    n_free_surface: int
    n_unknown: int
    neighbour_rebuilt: bool
    seconds: dict[str, float] = field(default_factory=dict)


class Simulation:
    """A running simulation: the particle state, the clock and one step()."""

    def __init__(self, case: Case, options: MethodOptions, dx: float, particles: Particles | None = None,
                 on_leave: str | None = None):
        self.case = case
        self.options = options
        self.dx = float(dx)
        self.particles = particles if particles is not None else build(case, dx, wall_layers(options.re_max_over_l0))
        self.dim = self.particles.dim
        if self.particles.n_fluid == 0:
            raise ValueError(f"case {case.name!r} has no fluid particles at dx = {dx}")
        on_leave = case.on_leave if on_leave is None else on_leave
        if on_leave not in ON_LEAVE:
            raise ValueError(f"on_leave = {on_leave!r}; choose one of {', '.join(ON_LEAVE)}")
        self.on_leave = on_leave
        self.time = 0.0
        self.step_index = 0
        # time = origin_time + (step - origin_step) * dt while dt stays the same, so that a run at
        # fixed dt has times that are exact multiples of it instead of accumulated sums
        self.clock_origin = (0.0, 0, 0.0)
        #: max |u_new - u_old| / dt over the active fluid of the last step (0 before the first, and
        #: without an acceleration limit)
        self.max_acceleration = 0.0
        self.inactive = np.zeros(self.particles.n_fluid, dtype=bool)
        self.frozen_pos = np.zeros((self.particles.n_fluid, self.particles.dim))
        self.n_fluid = self.particles.n_fluid
        self.n_pressure = self.particles.n_pressure
        self.re_n = options.re_n_over_l0 * dx
        self.re_lap = options.re_lap_over_l0 * dx
        self.n0_n, _ = fk.reference_lattice(self.dim, options.re_n_over_l0, dx)
        self.n0_lap, self.lam = fk.reference_lattice(self.dim, options.re_lap_over_l0, dx)
        self.inverse_distance_sum_n = fk.lattice_inverse_distance_sum(self.dim, options.re_n_over_l0, dx)
        self.inverse_distance_sum_lap = fk.lattice_inverse_distance_sum(self.dim, options.re_lap_over_l0, dx)
        self.count0_n = fk.lattice_neighbour_count(self.dim, options.re_n_over_l0)
        self.asymmetry_flat_n = fk.lattice_surface_asymmetry(self.dim, options.re_n_over_l0)
        # constant C of the HL pair weights C re/r^3 of the PPE Laplacian (None with the Eq. 6 one)
        self.hl_coefficient = None
        if options.laplacian == "hl":
            self.hl_coefficient = fk.hl_coefficient(self.dim, self.n0_lap)
        elif options.laplacian == "hl-normalised":
            self.hl_coefficient = fk.hl_normalised_coefficient(self.dim, self.re_lap, self.inverse_distance_sum_lap)
        # virtual surface particles: the number density V_flat of the void above a flat lattice
        # surface (re_n) and the lattice sum of the PPE Laplacian's pair weight (re_lap)
        self.void_density_flat = fk.lattice_surface_void_density(self.dim, options.re_n_over_l0)
        self.laplacian_lattice_sum = self.n0_lap
        if self.hl_coefficient is not None:
            self.laplacian_lattice_sum = fk.lattice_hl_weight_sum(self.dim, options.re_lap_over_l0, dx)
        self.gravity = np.array(case.gravity[: self.dim], dtype=np.float64)
        self.walls = MovingWalls(moving_walls(case), self.particles.moving_block, self.particles.pos)
        self.walls.place(self.particles.pos, self.particles.vel, self.time)
        self.cache = NeighbourCache(options.re_max_over_l0 * dx, options.re_n_over_l0 * dx,
                                    options.neighbour_skin_over_l0 * dx, self.n_pressure)
        # the AMG preconditioner of one step serves the following ones (ppe.HierarchyCache)
        self.hierarchy = ppe.HierarchyCache(self.n_pressure, smoother=self.options.ppe_smoother)
        self.probes = ProbeSet.create(case.gauges, self.particles.pos, self.particles.kind, dx)
        self.number_density = np.zeros(self.particles.n)
        self.free_surface = np.zeros(self.particles.n, dtype=bool)
        self.domain = np.array(case.domain_bounds(), dtype=np.float64)
        # sqrt(2 |g| H) over the initial fluid height H: the speed a flow released from rest
        # reaches; using it from the first step keeps dt from starting too long (measured: the
        # cmps-hs dam break at dx = 5 mm threw particles out within 0.04 s at dt = 1e-3 s)
        fluid_height = np.ptp(self.particles.pos[: self.n_fluid, -1]) + dx
        self.free_fall_speed = float(np.sqrt(2.0 * np.linalg.norm(self.gravity) * fluid_height))

    # --- time step -------------------------------------------------------------------------
    def time_step_limits(self) -> dict[str, float]:
        """Each limit on dt: the Courant condition on the fastest particle, moving walls included,
        (with time_step_speed = free-fall on at least the free-fall speed; with flow so from the first
        step only, and then dt at most DT_GROWTH times the last), the acceleration limit of
        acceleration_number on the last step's fastest-accelerating fluid particle, the viscous limit
        and dt_max."""
        o = self.options
        speed = np.sqrt((self.particles.vel**2).sum(axis=1)).max(initial=0.0)
        limits = {"dt_max": o.dt_max}
        if o.time_step_speed == "free-fall" or self.step_index == 0:
            speed = max(speed, self.free_fall_speed)
        else:
            limits["growth"] = DT_GROWTH * self.clock_origin[2]
        if speed > 0.0:
            limits["courant"] = o.courant * self.dx / speed
        if o.acceleration_number > 0.0 and self.max_acceleration > 0.0:
            limits["acceleration"] = o.acceleration_number * np.sqrt(self.dx / self.max_acceleration)
        if self.case.nu > 0.0:
            limits["viscous"] = o.viscous_number * self.dx**2 / self.case.nu
        return limits

    def time_step(self) -> float:
        return min(self.time_step_limits().values())

    def update_diagnostics(self) -> None:
        """Number density and free-surface flags of the current positions (a step leaves those of
        its prediction): what the initial snapshot shows instead of zeros. A fresh neighbour
        cache keeps the run's own lists, and so the run, as they were."""
        lists, _ = self.cache.fresh().get(self.particles.pos)
        self.number_density = fk.number_density(self.particles.pos, lists.near, self.re_n)
        role = self.roles(self.particles.pos, self.number_density, lists.near)
        self.free_surface = role == ROLE_DIRICHLET

    def roles(self, pos, nd, nbrs) -> np.ndarray:
        """PPE roles with the free-surface criterion of the options: n* < beta n0 (Eq. 8 test of
        Koshizuka & Oka 1996), and with number-density-and-count also N_i < ratio N0 (Tanaka &
        Masunaga 2010; N_i counted within re_n), with number-density-and-asymmetry also
        |F_i| > ratio |F_flat| (after Khayyer, Gotoh & Shao 2009; F_i within re_n)."""
        o, kind = self.options, self.particles.kind
        if o.free_surface == "number-density-and-count":
            count = fk.neighbour_count(pos, nbrs, self.re_n)
            role = fk.ppe_roles_counted(kind, nd, self.n0_n, o.beta, count, self.count0_n, o.free_surface_count_ratio)
        elif o.free_surface == "number-density-and-asymmetry":
            asymmetry = np.linalg.norm(fk.surface_asymmetry(pos, nbrs, self.re_n, self.n0_n), axis=1)
            role = fk.ppe_roles_asymmetric(kind, nd, self.n0_n, o.beta, asymmetry, self.asymmetry_flat_n,
                                           o.free_surface_asymmetry_ratio)
        else:
            role = fk.ppe_roles(kind, nd, self.n0_n, o.beta)
        if o.wall_pressure == "neumann":  # solids leave the PPE (Neumann walls)
            role[kind != KIND_FLUID] = ROLE_EXCLUDED
        return role

    def surface_rows(self, role) -> np.ndarray:
        """The surface rows of free_surface_stabilisation = virtual-particles: the fluid particles the
        free-surface criterion made Dirichlet (``role``), which become PPE unknowns with virtual
        particles at p = 0 in the void of their support (wall particles keep p = 0); none otherwise."""
        if self.options.free_surface_stabilisation != "virtual-particles":
            return np.zeros(role.shape, dtype=bool)
        return (role == ROLE_DIRICHLET) & (self.particles.kind == KIND_FLUID)

    def virtual_density(self, surface, nd) -> np.ndarray:
        """The number density V_i of the virtual particles that complete ``nd`` (Eq. 8 at re_n) at the
        surface rows (``surface``) for the density-error terms: V_flat, but no more than the deficit
        n0 - n*_i (fk.virtual_number_density; 0 elsewhere)."""
        return fk.virtual_number_density(surface.astype(np.int64), nd, self.n0_n, self.void_density_flat)

    def virtual_density_source(self, virtual, dt) -> np.ndarray:
        """What the density-error terms of the source gain when they see the completed number density
        n*_i + V_i (``virtual`` = V_i, :meth:`virtual_density`): those terms are linear in n, so the
        gain is their weight (density_relaxation with Eq. 10, density_error_weight with a
        higher-order source) times rho/dt^2 (-V_i/n0)."""
        o = self.options
        weight = o.density_relaxation if o.ppe_source == "density" else o.density_error_weight
        return -weight * self.case.rho / dt**2 * virtual / self.n0_n

    def shift(self, pos, vel, surface, dt) -> None:
        """Particle shifting of Lind et al. (2012) with the MPS kernel, in place on the fluid rows of
        ``pos``: dr_i = -A l0 |u_i| dt grad C_i (A = shifting_coefficient, grad C from
        fk.concentration_gradient over every neighbour within re_n, walls and dummies included, so
        that a wall does not draw fluid into it); at free-surface particles (``surface``) the
        component along the normal n = -grad C/|grad C| is removed, so the surface is not pushed
        outwards (the free-surface correction of Lind et al.); |dr_i| is then capped at
        shifting_max_over_l0 l0. Velocities are left as they are (see MethodOptions)."""
        o, nf = self.options, self.n_fluid
        lists, _ = self.cache.get(pos)
        grad_c = fk.concentration_gradient(pos, lists.near, self.re_n, self.n0_n)[:nf]
        speed = np.sqrt((vel[:nf] ** 2).sum(axis=1))
        dr = -(o.shifting_coefficient * self.dx * dt * speed)[:, None] * grad_c
        at_surface = surface[:nf]
        g = grad_c[at_surface]
        size = np.sqrt((g**2).sum(axis=1))
        normal = -g / np.where(size > 0.0, size, 1.0)[:, None]
        dr[at_surface] -= (dr[at_surface] * normal).sum(axis=1)[:, None] * normal
        length = np.sqrt((dr**2).sum(axis=1))
        cap = o.shifting_max_over_l0 * self.dx
        dr *= np.minimum(1.0, cap / np.where(length > 0.0, length, 1.0))[:, None]
        pos[:nf] += dr

    def viscous_term(self, pos, vel, nbrs) -> np.ndarray:
        if self.options.viscosity == "sbv":
            return fk.viscous_sbv(pos, vel, nbrs, self.re_lap, self.n0_lap, self.case.nu)
        if self.options.viscosity == "sbv-normalised":
            return fk.viscous_sbv_normalised(pos, vel, nbrs, self.re_lap, self.inverse_distance_sum_lap, self.case.nu)
        return self.case.nu * fk.laplacian(pos, vel, nbrs, self.re_lap, self.n0_lap, self.lam)

    def number_density_rate(self, pos, vel, nbrs) -> np.ndarray:
        """Dn/Dt of the higher-order source: the lattice-normalised Eq. 25 with hs-normalised,
        Eq. 25 itself with hs and hs-corrected."""
        if self.options.ppe_source == "hs-normalised":
            return fk.number_density_rate_normalised(pos, vel, nbrs, self.re_n, self.n0_n, self.inverse_distance_sum_n)
        return fk.number_density_rate(pos, vel, nbrs, self.re_n)

    def compensation_state(self, pos, vel, nbrs) -> tuple[np.ndarray, np.ndarray]:
        """What the error-compensating source needs of the state k given (the positions and
        velocities at the start of the step, before the prediction): n_k (Eq. 8) and (Dn/Dt)_k with
        the Dn/Dt kernel of the chosen source, both within re_n."""
        return fk.number_density(pos, nbrs, self.re_n), self.number_density_rate(pos, vel, nbrs)

    def error_compensation(self, nd, rate, surface, dt) -> np.ndarray:
        """The error-compensating source of Khayyer & Gotoh (2011) of every particle from n_k and
        (Dn/Dt)_k (:meth:`compensation_state`), in the sign of the chosen source
        (fk.error_compensating_source); at the surface rows of virtual-particles (``surface``) n_k is
        completed by the virtual particles, as the density-error terms are (:meth:`virtual_density`)."""
        nd = nd + self.virtual_density(surface, nd)
        return fk.error_compensating_source(nd, rate, self.n0_n, self.case.rho, dt,
                                            ppe_source_sign(self.options.ppe_source))

    def ppe_source(self, pos, vel, nbrs, nd, dt) -> np.ndarray:
        o, rho = self.options, self.case.rho
        if o.ppe_source == "density":
            return o.density_relaxation * fk.ppe_source_density(nd, self.n0_n, rho, dt)
        if o.ppe_source == "hs-normalised":
            rate = self.number_density_rate(pos, vel, nbrs)
            higher_order = ppe_source_sign(o.ppe_source) * rho / (self.n0_n * dt) * rate
        else:
            higher_order = ppe_source_sign(o.ppe_source) * fk.ppe_source_hs(pos, vel, nbrs, self.re_n, self.n0_n, rho, dt)
        if o.density_error_weight == 0.0:
            return higher_order
        return higher_order + o.density_error_weight * fk.ppe_source_density(nd, self.n0_n, rho, dt)

    def ppe_matrix(self, pos, role, p_known, nbrs, surface) -> tuple:
        """The PPE Laplacian over the unknowns and the Dirichlet part of its rows: Eq. 6, or with
        laplacian = hl / hl-normalised the HL pair weights C re/r^3 (Khayyer & Gotoh 2010), from the
        same assembly kernel. The surface rows of virtual-particles (``surface``, unknowns in
        ``role``) then get the virtual particles at p = 0 in the void of their support: c times
        their weight sum W_void,i (fk.void_weight, fk.void_weight_hl) subtracted from the diagonal, c
        the matrix's pair-weight constant, and nothing on the right-hand side."""
        if self.options.laplacian == "standard":
            matrix, dirichlet_term = fk.laplacian_matrix(pos, role, p_known, nbrs, self.re_lap, self.n0_lap, self.lam)
            coefficient, void_weight = 2.0 * self.dim / (self.n0_lap * self.lam), fk.void_weight
        else:
            matrix, dirichlet_term = fk.laplacian_matrix_hl(pos, role, p_known, nbrs, self.re_lap, self.hl_coefficient)
            coefficient, void_weight = self.hl_coefficient, fk.void_weight_hl
        if surface.any():
            void = void_weight(pos, surface.astype(np.int64), nbrs, self.re_lap, self.laplacian_lattice_sum)
            ppe.add_to_diagonal(matrix, -coefficient * void[role == ROLE_UNKNOWN])
        return matrix, dirichlet_term

    def solid_gravity(self, t) -> np.ndarray:
        """The g of the Neumann wall condition at time t: the case's, or per particle g - d''(t) on
        the moving blocks (MovingWalls.effective_gravity)."""
        if not self.walls:
            return self.gravity
        return self.walls.effective_gravity(self.gravity, self.particles.n, t)

    def neumann_wall_term(self, pos, nbrs, t) -> np.ndarray:
        """The known wall part of every fluid row (wall_pressure = neumann) at time t, with the pair
        weights of :meth:`ppe_matrix`, so that a hydrostatic field satisfies the rows exactly whichever
        Laplacian."""
        kind, gravity, rho = self.particles.kind, self.solid_gravity(t), self.case.rho
        if self.options.laplacian == "standard":
            return fk.neumann_wall_term(pos, kind, gravity, rho, nbrs, self.re_lap, self.n0_lap, self.lam)
        return fk.neumann_wall_term_hl(pos, kind, gravity, rho, nbrs, self.re_lap, self.hl_coefficient)

    def pressure_gradient(self, pos, p, nbrs, role) -> np.ndarray:
        """The gradient form of the options over ``nbrs`` within re_n; with gradient_correction = gc
        its factor Ds/n0 is replaced by the corrective matrices of these positions and this list
        (Khayyer & Gotoh 2011; fk.gradient_correction_matrices); with free_surface_stabilisation =
        space-potential and virtual-particles plus the term of the void beside the free surface,
        filled at the Dirichlet pressure 0, for the particles that ``fk.space_potential_receivers``
        picks from ``role`` (the free-surface criterion's, before virtual-particles turns its
        surface rows into unknowns) over the same list (see MethodOptions)."""
        o = self.options
        grad = getattr(fk, GRADIENT_KERNELS[o.gradient])(pos, p, nbrs, self.re_n, self.n0_n)
        if o.gradient_correction == "gc":
            matrices, _ = fk.gradient_correction_matrices(pos, nbrs, self.re_n, self.n0_n,
                                                          o.gradient_correction_eigenvalue_ratio)
            grad = fk.corrected_gradient(grad, matrices, self.n0_n)
        if o.free_surface_stabilisation in ("space-potential", "virtual-particles"):
            receives = fk.space_potential_receivers(pos, role, nbrs, self.re_n)
            grad += fk.space_potential_gradient(pos, p, receives, nbrs, self.re_n, self.n0_n, o.gradient, p_s=0.0)
        return grad

    def step(self) -> StepStats:
        o, part, nf, npr = self.options, self.particles, self.n_fluid, self.n_pressure
        seconds: dict[str, float] = {}
        clock = wallclock.perf_counter

        def lap(name, start):
            seconds[name] = seconds.get(name, 0.0) + clock() - start
            return clock()

        t0 = clock()
        dt = self.time_step()
        time_new, _ = self._clock_after(dt)
        lists, rebuilt = self.cache.get(part.pos)
        t0 = lap("neighbours", t0)
        if o.error_compensation == "ecs":
            # from the state k, before the prediction moves the particles
            state_k = self.compensation_state(part.pos, part.vel, lists.near)
            t0 = lap("operators", t0)

        # prediction (Eq. 20)
        vel_star = part.vel.copy()
        visc = self.viscous_term(part.pos, part.vel, lists.wide)
        vel_star[:nf] += dt * (self.gravity + visc[:nf])
        pos_star = part.pos.copy()
        pos_star[:nf] += dt * vel_star[:nf]
        self.walls.place(pos_star, vel_star, time_new)
        t0 = lap("operators", t0)
        if o.collision:
            self._collide(pos_star, vel_star, lists.near, dt)
            t0 = lap("operators", t0)
        lists, rebuilt_star = self.cache.get(pos_star)
        rebuilt |= rebuilt_star
        t0 = lap("neighbours", t0)

        # number density and free surface (Eq. 8)
        nd = fk.number_density(pos_star, lists.near, self.re_n)
        role = self.roles(pos_star, nd, lists.near)
        # virtual-particles: the free-surface fluid particles join the unknowns (role keeps the
        # criterion's flags for the gradient, the shifting and the output)
        surface = self.surface_rows(role)
        ppe_role = np.where(surface, ROLE_UNKNOWN, role)
        source = self.ppe_source(pos_star, vel_star, lists.near, nd, dt)
        if surface.any():
            source += self.virtual_density_source(self.virtual_density(surface, nd), dt)
        if o.error_compensation == "ecs":
            source += self.error_compensation(*state_k, surface, dt)
        t0 = lap("operators", t0)

        # PPE (Eq. 10 / Eq. 26 with the Eq. 6 Laplacian, or HL)
        p_known = np.zeros(part.n)
        matrix, dirichlet_term = self.ppe_matrix(pos_star, ppe_role, p_known, lists.wide, surface)
        unknown = ppe_role == ROLE_UNKNOWN
        rhs = source[unknown] - dirichlet_term
        if o.wall_pressure == "neumann":
            rhs -= self.neumann_wall_term(pos_star, lists.wide, time_new)[unknown]
        t0 = lap("ppe_assembly", t0)
        try:
            solution = ppe.solve(matrix, rhs, o.ppe_solver, o.ppe_tolerance,
                                 o.ppe_max_iterations, guess=part.p[unknown],
                                 compressibility_shift=self.case.rho * o.compressibility / dt**2,
                                 reuse=(self.hierarchy, np.flatnonzero(unknown)), smoother=o.ppe_smoother)
        except ppe.PPEError as error:
            raise SimulationError(str(error), self.step_index + 1, self.time + dt) from error
        t0 = lap("ppe_solve", t0)
        p = p_known
        p[unknown] = solution.pressure
        if o.clip_negative_pressure:
            np.maximum(p, 0.0, out=p)

        # correction (Eq. 21 with Eq. 4 or Eq. 14), at the predicted positions over the gradient's
        # own list: the one the corrective matrices of gradient_correction = gc are summed over too
        if o.wall_pressure == "neumann":
            # solids get the hydrostatic extrapolation of the fluid pressure and join the gradient
            p = fk.solid_pressure(pos_star, p, part.kind, self.solid_gravity(time_new), self.case.rho, lists.wide,
                                  self.re_lap)
            if o.clip_negative_pressure:
                np.maximum(p, 0.0, out=p)
            grad = self.pressure_gradient(pos_star, p, lists.near, role)
        else:
            grad = self.pressure_gradient(pos_star[:npr], p[:npr], lists.pressure, role[:npr])
        correction = -dt / self.case.rho * grad[:nf]
        vel_new, pos_new = vel_star, pos_star
        vel_new[:nf] += correction
        pos_new[:nf] += dt * correction
        if o.shifting == "lind":
            # after the correction, from the corrected positions, with this step's surface flags
            self.shift(pos_new, vel_new, role == ROLE_DIRICHLET, dt)
        t0 = lap("operators", t0)

        if o.acceleration_number > 0.0:
            change = vel_new[:nf][~self.inactive] - part.vel[:nf][~self.inactive]
            self.max_acceleration = float(np.sqrt((change**2).sum(axis=1)).max(initial=0.0)) / dt
        part.pos, part.vel, part.p = pos_new, vel_new, p
        self.number_density = nd
        self.free_surface = role == ROLE_DIRICHLET
        self._advance_clock(dt)
        self._check_state()
        lap("python", t0)
        return StepStats(self.step_index, self.time, dt, solution.iterations, solution.residual,
                         int(np.count_nonzero(self.free_surface[:nf])), int(np.count_nonzero(unknown)), rebuilt,
                         seconds)

    def _collide(self, pos, vel, nbrs, dt) -> None:
        """Collision model of the original MPS codes: approaching pairs closer than the collision
        distance exchange momentum with restitution e; the position moves with the velocity."""
        du = fk.collision(pos, vel, self.particles.kind, nbrs, self.options.collision_distance_over_l0 * self.dx,
                          self.options.restitution)
        vel[: self.n_fluid] += du[: self.n_fluid]
        pos[: self.n_fluid] += dt * du[: self.n_fluid]

    def _clock_after(self, dt: float) -> tuple[float, tuple[float, int, float]]:
        """(the time after a step of dt, the clock origin it is counted from)."""
        origin = origin_time, origin_step, origin_dt = self.clock_origin
        if dt != origin_dt:
            origin = origin_time, origin_step, origin_dt = self.time, self.step_index, dt
        return origin_time + (self.step_index + 1 - origin_step) * dt, origin

    def _advance_clock(self, dt: float) -> None:
        self.time, self.clock_origin = self._clock_after(dt)
        self.step_index += 1

    def _check_state(self) -> None:
        part, nf = self.particles, self.n_fluid
        if self.inactive.any():
            part.pos[:nf][self.inactive] = self.frozen_pos[self.inactive]
            part.vel[:nf][self.inactive] = 0.0
            part.p[:nf][self.inactive] = 0.0
        moving = part.pos[:nf]
        if not (np.isfinite(moving).all() and np.isfinite(part.vel).all() and np.isfinite(part.p).all()):
            raise SimulationError("the state contains NaN or Inf (unstable: try a smaller courant or dt_max)",
                                  self.step_index, self.time)
        x0, z0, x1, z1 = self.domain
        outside = ((moving[:, 0] < x0) | (moving[:, 0] > x1) | (moving[:, -1] < z0) | (moving[:, -1] > z1)) & ~self.inactive
        if not outside.any():
            return
        if self.on_leave == "stop":
            raise SimulationError(f"{int(outside.sum())} fluid particle(s) left the domain "
                                  f"[{x0:g}, {x1:g}] x [{z0:g}, {z1:g}] m (first: id {int(part.ids[:nf][outside][0])}); "
                                  "try a smaller courant number, a larger domain or on_leave = deactivate",
                                  self.step_index, self.time)
        # deactivated particles stay frozen where they left, with no velocity and no pressure
        self.inactive |= outside
        self.frozen_pos[outside] = moving[outside]
        part.vel[:nf][outside] = 0.0
        part.p[:nf][outside] = 0.0

    # --- state for checkpoints ---------------------------------------------------------------

    def state(self) -> dict[str, np.ndarray]:
        """The full float64 state: arrays, clock, step and the preconditioner's set-up (what a
        bitwise restart needs). Taking it changes nothing, so a run does not depend on how often
        its state is saved."""
        part = self.particles
        arrays = {"pos": part.pos, "vel": part.vel, "p": part.p, "number_density": self.number_density,
                  "free_surface": self.free_surface, "inactive": self.inactive, "frozen_pos": self.frozen_pos}
        state = {name: np.array(value, copy=True) for name, value in arrays.items()}
        state["clock"] = np.array([self.time, float(self.step_index), *self.clock_origin, self.max_acceleration],
                                  dtype=np.float64)
        state.update(self.hierarchy.state())
        return state

    def restore(self, state: dict[str, np.ndarray]) -> None:
        part = self.particles
        if state["pos"].shape != part.pos.shape:
            raise ValueError(f"checkpoint holds {state['pos'].shape[0]} particles, the case builds {part.n}")
        part.pos, part.vel, part.p = (np.ascontiguousarray(state[k], dtype=np.float64) for k in ("pos", "vel", "p"))
        self.number_density = np.array(state["number_density"], dtype=np.float64)
        self.free_surface = np.array(state["free_surface"], dtype=bool)
        self.inactive = np.array(state["inactive"], dtype=bool)
        self.frozen_pos = np.array(state["frozen_pos"], dtype=np.float64)
        # a checkpoint written before issue 15 holds no acceleration: its runs never used one
        time, step, origin_time, origin_step, origin_dt, self.max_acceleration = (
            float(v) for v in np.append(state["clock"], 0.0)[:6])
        self.time, self.step_index = time, int(step)
        self.clock_origin = (origin_time, int(origin_step), origin_dt)
        self.cache = self.cache.fresh()
        self.hierarchy.restore(state)

    def sample_probes(self) -> tuple[np.ndarray, np.ndarray]:
        return self.probes.sample(self.particles.pos, self.particles.p, self.particles.kind)

    # --- the time loop ------------------------------------------------------------------------

    def finished(self, t_end: float) -> bool:
        return self.time >= t_end * (1.0 - 1e-12)

    def advance(self, t_end: float, schedule: OutputSchedule | StepSchedule | None = None, observers=(),
                max_steps: int | None = None) -> None:
        """Steps until ``t_end`` (or ``max_steps`` steps in all); after every step each observer
        is called as ``observer(simulation, stats, snapshot_due)``. A snapshot is due at the
        schedule's output times (none without one) and after the last step. The only time loop of mpsval:
        simulate(), the runner and the V&V use it."""
        while not self.finished(t_end) and (max_steps is None or self.step_index < max_steps):
            stats = self.step()
            last = self.finished(t_end) or (max_steps is not None and self.step_index >= max_steps)
            due = (schedule is not None and schedule.due(self)) or last
            for observer in observers:
                observer(self, stats, due)


class OutputSchedule:
    """Snapshots at the first step at or after each multiple of the output interval."""

    def __init__(self, interval: float, next_time: float | None = None):
        self.interval = fk.positive("output_interval", interval)
        self.next_time = interval if next_time is None else next_time
        #: (step, output time) of the last snapshot found due: the time it was due for
        self.last_due: tuple[int, float] | None = None

    def due(self, sim: Simulation) -> bool:
        time = sim.time
        if time < self.next_time * (1.0 - 1e-9):
            return False
        self.last_due = (sim.step_index, self.next_time)
        while self.next_time <= time * (1.0 + 1e-9):
            self.next_time += self.interval
        return True


class StepSchedule:
    """Snapshots every ``every`` steps."""

    def __init__(self, every: int):
        if int(every) < 1:
            raise ValueError(f"snapshot_every must be at least 1, got {every!r}")
        self.every = int(every)

    def due(self, sim: Simulation) -> bool:
        return sim.step_index % self.every == 0


def resolve(case: Case, method: str | MethodOptions | None, dx: float | None, t_end: float | None,
            options: dict | None) -> tuple[MethodOptions, float, float]:
    """Options, dx and t_end of a run: the call's values over the case's own.

    A preset name (or None: the case's method) takes the case's ``[options]`` and then
    ``options`` over it; a MethodOptions object is used as given, with ``options`` over it.
    Errors are OptionError naming the field."""
    if isinstance(method, MethodOptions):
        opts = method_options(method, options)
    else:
        preset = method_options(case.method if method is None else method)
        try:
            opts = method_options(preset, {**case.options, **(options or {})})
        except OptionError as error:
            raise OptionError(f"options: {error}") from None
    dx = case.dx if dx is None else fk.positive("dx", dx)
    t_end = case.t_end if t_end is None else fk.positive("t_end", t_end)
    return opts, dx, t_end


