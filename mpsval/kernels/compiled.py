"""Typed wrappers over the Fortran/OpenMP kernels in ``mpsval._kernels``.

Every wrapper checks shapes, dtypes (float64 / int64), memory order and finiteness before the
call, passes positions as the ``(dim, n)`` Fortran view of a C-ordered ``(n, dim)`` array (no
copy), and turns the kernel's ``info`` code into :class:`KernelError`. Results come back as
C-ordered ``(n,)`` or ``(n, dim)`` arrays. Equation numbers are those of Gotoh & Khayyer (2008).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from mpsval._kernels import mps_api as _api
from mpsval.kernels.arrays import (
    Neighbours,
    float_array,
    float_vector,
    int_array,
    positions,
    positive,
)
from mpsval.kernels.constants import (
    GRADIENT_PAIR_FACTORS,
    INFO_MESSAGES,
    KIND_DUMMY,
    KIND_FLUID,
    ROLE_EXCLUDED,
    ROLE_UNKNOWN,
)


class KernelError(RuntimeError):
    """A Fortran kernel returned a non-zero info code."""

    def __init__(self, kernel: str, info: int):
        self.kernel = kernel
        self.info = int(info)
        reason = INFO_MESSAGES.get(self.info, "unknown error")
        super().__init__(f"{kernel}: {reason} (info = {self.info})")


#: the outputs of ``mps_api.api_constants``, in order: the Fortran names of the shared codes
CONSTANT_NAMES = (
    "kind_fluid", "kind_wall", "kind_dummy", "role_unknown", "role_dirichlet", "role_excluded",
    "info_ok", "info_bad_dim", "info_bad_radius", "info_nonfinite", "info_coincident", "info_bad_csr",
    "info_grid_too_large", "info_bad_size", "info_bad_role", "info_unsorted_rows",
)


def constants() -> dict[str, int]:
    """The particle kinds, PPE roles and info codes as the Fortran modules define them, by their
    Fortran names (:mod:`mpsval.kernels.constants` mirrors them in upper case)."""
    return {name: int(value) for name, value in zip(CONSTANT_NAMES, _api.api_constants(), strict=True)}


def _check_info(kernel: str, info) -> None:
    if int(info) != 0:
        raise KernelError(kernel, info)


def _operator_inputs(pos, nbrs: Neighbours, re) -> tuple[np.ndarray, float]:
    pos = positions(pos)
    if not isinstance(nbrs, Neighbours):
        raise TypeError(f"nbrs must be a Neighbours list, got {type(nbrs).__name__}")
    if nbrs.n != pos.shape[0]:
        raise ValueError(f"nbrs has {nbrs.n} rows but pos has {pos.shape[0]} particles")
    re = positive("re", re)
    if re > nbrs.radius:
        raise ValueError(f"re = {re} exceeds the neighbour-list radius {nbrs.radius}: rebuild the list")
    return pos, re


def _csr(nbrs: Neighbours) -> dict:
    return {"offsets": nbrs.offsets, "indices": nbrs.indices, "nnz": nbrs.nnz}


def weight(r, re) -> np.ndarray:
    """Kernel w(r) = re/r - 1 for r < re, else 0 (Eq. 9)."""
    r = np.ascontiguousarray(r, dtype=np.float64)
    flat = float_array("r", r.reshape(-1), (r.size,))
    return _api.api_weight(r=flat, re=positive("re", re), n=flat.size).reshape(r.shape)


def reference_lattice(dim: int, re_over_l0: float, l0: float = 1.0) -> tuple[float, float]:
    """n0 (Eq. 8) and lambda (Eq. 7) of an interior particle of a square/cubic lattice."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    n0, lam, info = _api.api_reference_lattice(dim=dim, re_over_l0=positive("re_over_l0", re_over_l0),
                                               l0=positive("l0", l0))
    _check_info("reference_lattice", info)
    return float(n0), float(lam)


def lattice_inverse_distance_sum(dim: int, re_over_l0: float, l0: float = 1.0) -> float:
    """Sum of 1/r over the reference-lattice neighbours 0 < r < re: the lattice sum that
    normalises :func:`number_density_rate_normalised` and :func:`viscous_sbv_normalised`."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    total, info = _api.api_lattice_inverse_distance_sum(dim=dim, re_over_l0=positive("re_over_l0", re_over_l0),
                                                        l0=positive("l0", l0))
    _check_info("lattice_inverse_distance_sum", info)
    return float(total)


def lattice_neighbour_count(dim: int, re_over_l0: float) -> int:
    """Number N0 of neighbours 0 < r < re of an interior particle of the square/cubic lattice
    (12 in 2-D at re = 2.1 l0): the reference of :func:`ppe_roles_counted`."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    count, info = _api.api_lattice_neighbour_count(dim=dim, re_over_l0=positive("re_over_l0", re_over_l0))
    _check_info("lattice_neighbour_count", info)
    return int(count)


def neighbours(pos, radius) -> Neighbours:
    """Cell-linked-list neighbour search (count pass, then fill pass) into a CSR list."""
    pos = positions(pos)
    radius = positive("radius", radius)
    n, dim = pos.shape
    offsets, info = _api.api_count_neighbours(pos=pos.T, radius=radius, dim=dim, n=n)
    _check_info("count_neighbours", info)
    indices, info = _api.api_fill_neighbours(pos=pos.T, radius=radius, offsets=offsets, nnz=int(offsets[-1]),
                                             dim=dim, n=n)
    _check_info("fill_neighbours", info)
    return Neighbours(offsets, indices, radius)


def sublist(pos, nbrs: Neighbours, radius, count: int | None = None) -> Neighbours:
    """The pairs of ``nbrs`` with |r_j - r_i| <= radius among particles 0..count-1 (default
    all): the list a fresh search of ``pos[:count]`` at that radius gives, when ``nbrs`` was
    built from the same positions at a radius at least as large."""
    pos = positions(pos)
    if not isinstance(nbrs, Neighbours):
        raise TypeError(f"nbrs must be a Neighbours list, got {type(nbrs).__name__}")
    n = pos.shape[0]
    if nbrs.n != n:
        raise ValueError(f"nbrs has {nbrs.n} rows but pos has {n} particles")
    radius = positive("radius", radius)
    if radius > nbrs.radius:
        raise ValueError(f"radius = {radius} exceeds the radius {nbrs.radius} of the list it is taken from")
    count = n if count is None else int(count)
    if not 0 <= count <= n:
        raise ValueError(f"count = {count} must lie in [0, {n}]")
    common = {"pos": pos.T, "radius": radius, "m": count, **_csr(nbrs)}
    offsets, info = _api.api_count_sublist(**common)
    _check_info("count_sublist", info)
    indices, info = _api.api_fill_sublist(sub_offsets=offsets, sub_nnz=int(offsets[-1]), **common)
    _check_info("fill_sublist", info)
    return Neighbours(offsets, indices, radius)


def number_density(pos, nbrs: Neighbours, re) -> np.ndarray:
    """Particle number density (Eq. 8)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    nd, info = _api.api_number_density(pos=pos.T, re=re, **_csr(nbrs))
    _check_info("number_density", info)
    return nd


def _pressure_gradient(kernel, name, pos, p, nbrs, re, n0):
    pos, re = _operator_inputs(pos, nbrs, re)
    p = float_array("p", p, (pos.shape[0],))
    grad, info = kernel(pos=pos.T, p=p, re=re, n0=positive("n0", n0), **_csr(nbrs))
    _check_info(name, info)
    return grad.T


def gradient_standard(pos, p, nbrs: Neighbours, re, n0) -> np.ndarray:
    """Standard MPS pressure gradient with p-hat = neighbourhood minimum (Eqs. 4-5)."""
    return _pressure_gradient(_api.api_gradient_standard, "gradient_standard", pos, p, nbrs, re, n0)


def gradient_cmps(pos, p, nbrs: Neighbours, re, n0) -> np.ndarray:
    """CMPS anti-symmetric pressure gradient (Eq. 14)."""
    return _pressure_gradient(_api.api_gradient_cmps, "gradient_cmps", pos, p, nbrs, re, n0)


def gradient_cmps_corrected(pos, p, nbrs: Neighbours, re, n0) -> np.ndarray:
    """Consistent anti-symmetric gradient: Eq. 14 without its p-hat terms (see mps_operators)."""
    return _pressure_gradient(_api.api_gradient_cmps_corrected, "gradient_cmps_corrected", pos, p, nbrs, re, n0)


def laplacian(pos, field, nbrs: Neighbours, re, n0, lam) -> np.ndarray:
    """Laplacian (Eq. 6) of a scalar ``(n,)`` or of each component of an ``(n, m)`` field."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n = pos.shape[0]
    scales = {"re": re, "n0": positive("n0", n0), "lambda": positive("lam", lam)}
    if isinstance(field, np.ndarray) and field.ndim == 1:
        phi = float_array("field", field, (n,))
        lap, info = _api.api_laplacian_scalar(pos=pos.T, phi=phi, **scales, **_csr(nbrs))
        _check_info("laplacian_scalar", info)
        return lap
    if not isinstance(field, np.ndarray) or field.ndim != 2:
        raise ValueError("field must be an (n,) scalar or an (n, m) vector field")
    u = float_array("field", field, (n, field.shape[1]))
    lap, info = _api.api_laplacian_vector(pos=pos.T, u=u.T, **scales, **_csr(nbrs))
    _check_info("laplacian_vector", info)
    return lap.T


def _velocity(pos, u) -> np.ndarray:
    return float_array("u", u, pos.shape)


def _viscosity(nu) -> float:
    nu = float(nu)
    if not (np.isfinite(nu) and nu >= 0.0):
        raise ValueError(f"nu must be non-negative and finite, got {nu!r}")
    return nu


def viscous_sbv(pos, u, nbrs: Neighbours, re, n0, nu) -> np.ndarray:
    """Strain-based viscous term exactly as printed (Eqs. 15-18)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    u = _velocity(pos, u)
    visc, info = _api.api_viscous_sbv(pos=pos.T, u=u.T, re=re, n0=positive("n0", n0), nu=_viscosity(nu),
                                      **_csr(nbrs))
    _check_info("viscous_sbv", info)
    return visc.T


def viscous_sbv_normalised(pos, u, nbrs: Neighbours, re, sum_inv_r, nu) -> np.ndarray:
    """Strain-based viscous term with the true sign of grad_i w_ij and the lattice normalisation
    n_S = (dim+3)/(2 dim (dim+2)) re sum_lattice 1/r in place of n0 (see mps_operators);
    ``sum_inv_r`` from :func:`lattice_inverse_distance_sum` for the same re/l0 and l0."""
    pos, re = _operator_inputs(pos, nbrs, re)
    u = _velocity(pos, u)
    visc, info = _api.api_viscous_sbv_normalised(pos=pos.T, u=u.T, re=re, sum_inv_r=positive("sum_inv_r", sum_inv_r),
                                                 nu=_viscosity(nu), **_csr(nbrs))
    _check_info("viscous_sbv_normalised", info)
    return visc.T


def number_density_rate(pos, u, nbrs: Neighbours, re) -> np.ndarray:
    """Dn/Dt of Eqs. 24-25 for the velocity field u."""
    pos, re = _operator_inputs(pos, nbrs, re)
    u = _velocity(pos, u)
    rate, info = _api.api_number_density_rate(pos=pos.T, u=u.T, re=re, **_csr(nbrs))
    _check_info("number_density_rate", info)
    return rate


def number_density_rate_normalised(pos, u, nbrs: Neighbours, re, n0, sum_inv_r) -> np.ndarray:
    """Eq. 25 scaled by dim n0 / (re sum_lattice 1/r), so that a linear velocity on the reference
    lattice gives exactly -n0 div u (see mps_operators); ``sum_inv_r`` from
    :func:`lattice_inverse_distance_sum` for the same re/l0 and l0."""
    pos, re = _operator_inputs(pos, nbrs, re)
    u = _velocity(pos, u)
    rate, info = _api.api_number_density_rate_normalised(pos=pos.T, u=u.T, re=re, n0=positive("n0", n0),
                                                         sum_inv_r=positive("sum_inv_r", sum_inv_r), **_csr(nbrs))
    _check_info("number_density_rate_normalised", info)
    return rate


def ppe_source_density(nd, n0, rho, dt) -> np.ndarray:
    """Standard PPE source rho/dt^2 (n0 - n*)/n0 (Eq. 10)."""
    nd = float_vector("nd", nd)
    return _api.api_ppe_source_density(nd=nd, n0=positive("n0", n0), rho=positive("rho", rho),
                                       dt=positive("dt", dt), n=nd.size)


def ppe_source_hs(pos, u, nbrs: Neighbours, re, n0, rho, dt) -> np.ndarray:
    """Higher-order PPE source of CMPS-HS as printed, rho/(n0 dt) Dn/Dt (Eq. 26)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    u = _velocity(pos, u)
    rhs, info = _api.api_ppe_source_hs(pos=pos.T, u=u.T, re=re, n0=positive("n0", n0), rho=positive("rho", rho),
                                       dt=positive("dt", dt), **_csr(nbrs))
    _check_info("ppe_source_hs", info)
    return rhs


def _kinds(particle_kind, n) -> np.ndarray:
    particle_kind = int_array("kind", particle_kind, (n,))
    if n and (particle_kind.min() < KIND_FLUID or particle_kind.max() > KIND_DUMMY):
        raise ValueError("kind must be 0 (fluid), 1 (wall) or 2 (dummy)")
    return particle_kind


def ppe_roles(particle_kind, nd, n0, beta) -> np.ndarray:
    """PPE roles: dummy -> excluded; n* < beta n0 -> Dirichlet (free surface); else unknown."""
    nd = float_vector("nd", nd)
    particle_kind = _kinds(particle_kind, nd.size)
    beta = positive("beta", beta)
    return _api.api_ppe_roles(particle_kind=particle_kind, nd=nd, n0=positive("n0", n0), beta=beta, n=nd.size)


def neighbour_count(pos, nbrs: Neighbours, re) -> np.ndarray:
    """Neighbour count N_i = #{j : 0 < r_ij < re} (Tanaka & Masunaga 2010), int64."""
    pos, re = _operator_inputs(pos, nbrs, re)
    count, info = _api.api_neighbour_count(pos=pos.T, re=re, **_csr(nbrs))
    _check_info("neighbour_count", info)
    return count


def ppe_roles_counted(particle_kind, nd, n0, beta, count, count0: int, count_ratio) -> np.ndarray:
    """PPE roles with the neighbour-count criterion (Tanaka & Masunaga 2010): dummy -> excluded;
    n* < beta n0 and N_i < count_ratio N0 -> Dirichlet (free surface); else unknown. ``count``
    from :func:`neighbour_count` at the number-density radius, ``count0`` from
    :func:`lattice_neighbour_count` at the same re/l0."""
    nd = float_vector("nd", nd)
    n = nd.size
    particle_kind = _kinds(particle_kind, n)
    count = int_array("count", count, (n,))
    count0 = int(count0)
    if count0 < 1:
        raise ValueError(f"count0 must be a positive neighbour count, got {count0!r}")
    count_ratio = float(count_ratio)
    if not 0.0 < count_ratio <= 1.0:
        raise ValueError(f"count_ratio must lie in (0, 1], got {count_ratio!r}")
    return _api.api_ppe_roles_counted(particle_kind=particle_kind, nd=nd, n0=positive("n0", n0),
                                      beta=positive("beta", beta), count=count, count0=count0,
                                      count_ratio=count_ratio, n=n)


def concentration_gradient(pos, nbrs: Neighbours, re, n0) -> np.ndarray:
    """grad C_i = Ds/n0 sum_j w_ij (r_j - r_i)/r_ij^2 over every neighbour: the concentration
    gradient of Lind et al. (2012) particle shifting with the MPS kernel (see mps_operators)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    grad, info = _api.api_concentration_gradient(pos=pos.T, re=re, n0=positive("n0", n0), **_csr(nbrs))
    _check_info("concentration_gradient", info)
    return grad.T


def _gravity(gravity, n, dim) -> np.ndarray:
    """g of every particle as the (dim, n) Fortran array: one vector (dim,) for all, or one per
    particle (n, dim) (g - a_wall on accelerating walls, see mps_boundary)."""
    gravity = np.asarray(gravity, dtype=np.float64)
    if gravity.shape == (dim,):
        gravity = np.broadcast_to(gravity, (n, dim))
    gravity = float_array("gravity", np.ascontiguousarray(gravity), (n, dim))
    return gravity.T


def neumann_wall_term(pos, particle_kind, gravity, rho, nbrs: Neighbours, re, n0, lam) -> np.ndarray:
    """Known part 2Ds/(n0 lambda) sum_{j solid} w_ij rho g_j.(r_j - r_i) of every fluid row of the Eq. 6
    PPE when walls and dummies leave it (Neumann walls, see mps_boundary); 0 at solid particles.
    ``gravity``: g (dim,) or g_j of every particle (n, dim)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n, dim = pos.shape
    term, info = _api.api_neumann_wall_term(pos=pos.T, particle_kind=_kinds(particle_kind, n),
                                            gravity=_gravity(gravity, n, dim), rho=positive("rho", rho), re=re,
                                            n0=positive("n0", n0), **{"lambda": positive("lam", lam)}, **_csr(nbrs))
    _check_info("neumann_wall_term", info)
    return term


def solid_pressure(pos, p, particle_kind, gravity, rho, nbrs: Neighbours, re) -> np.ndarray:
    """p with the wall and dummy entries replaced by the w-weighted hydrostatic extrapolation
    sum_j w_ij (p_j + rho g_i.(r_i - r_j)) / sum_j w_ij over their fluid neighbours (see mps_boundary);
    ``gravity`` as in :func:`neumann_wall_term`."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n, dim = pos.shape
    out, info = _api.api_solid_pressure(pos=pos.T, p=float_array("p", p, (n,)), particle_kind=_kinds(particle_kind, n),
                                        gravity=_gravity(gravity, n, dim), rho=positive("rho", rho), re=re, **_csr(nbrs))
    _check_info("solid_pressure", info)
    return out


def collision(pos, u, particle_kind, nbrs: Neighbours, distance, restitution) -> np.ndarray:
    """Velocity changes of the collision model of the original MPS codes (see mps_boundary)."""
    distance = positive("distance", distance)
    pos, _ = _operator_inputs(pos, nbrs, distance)
    u = _velocity(pos, u)
    particle_kind = _kinds(particle_kind, pos.shape[0])
    restitution = float(restitution)
    if not 0.0 <= restitution <= 1.0:
        raise ValueError(f"restitution must lie in [0, 1], got {restitution!r}")
    du, info = _api.api_collision(pos=pos.T, u=u.T, particle_kind=particle_kind, distance=distance,
                                  restitution=restitution, **_csr(nbrs))
    _check_info("collision", info)
    return du.T


def _laplacian_matrix(fill, kernel: str, pos, role, p, nbrs: Neighbours, re, constants: dict):
    """Count pass, then the fill pass ``fill`` with its ``constants``: the CSR matrix over the
    unknowns and the Dirichlet part of each row (see :func:`laplacian_matrix`)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n = pos.shape[0]
    role = int_array("role", role, (n,))
    if n and (role.min() < ROLE_UNKNOWN or role.max() > ROLE_EXCLUDED):
        raise ValueError("role must be 0 (unknown), 1 (Dirichlet) or 2 (excluded)")
    p = float_array("p", p, (n,))
    nunknown = int(np.count_nonzero(role == ROLE_UNKNOWN))
    common = {"pos": pos.T, "role": role, "re": re, **_csr(nbrs)}
    row_ptr, info = _api.api_count_laplacian_matrix(nunknown=nunknown, **common)
    _check_info("count_laplacian_matrix", info)
    nnz_matrix = int(row_ptr[-1])
    cols, vals, dirichlet_term, info = fill(p=p, **constants, nunknown=nunknown, nnz_matrix=nnz_matrix,
                                            row_ptr=row_ptr, **common)
    _check_info(kernel, info)
    matrix = sp.csr_matrix((vals, cols, row_ptr), shape=(nunknown, nunknown))
    # promised to scipy because the fill pass returns INFO_UNSORTED_ROWS unless every row's columns rise strictly
    matrix.has_sorted_indices = True
    return matrix, dirichlet_term


def laplacian_matrix(pos, role, p, nbrs: Neighbours, re, n0, lam) -> tuple[sp.csr_matrix, np.ndarray]:
    """The Eq. 6 Laplacian over the unknown particles (role 0) as a CSR matrix (rows in particle
    order), and the Dirichlet part ``2Ds/(n0 lambda) sum_{j Dirichlet} w_ij p_j`` of each row,
    to be subtracted from the right-hand side. Excluded particles (role 2) take no part.

    Coincident particles are refused by the count pass (info 4); a neighbour row that is not
    strictly ascending by the fill pass (info 9), since the matrix is declared sorted to scipy."""
    return _laplacian_matrix(_api.api_fill_laplacian_matrix, "fill_laplacian_matrix", pos, role, p, nbrs, re,
                             {"n0": positive("n0", n0), "lambda": positive("lam", lam)})


def threads() -> tuple[int, int]:
    """(maximum OpenMP threads, threads a parallel region of the extension really used)."""
    max_threads, used = _api.api_threads()
    return int(max_threads), int(used)


def set_threads(count: int) -> None:
    """Number of OpenMP threads for the following kernel calls."""
    if int(count) < 1:
        raise ValueError(f"threads must be at least 1, got {count!r}")
    _api.api_set_threads(count=int(count))


def error_compensating_source(nd, rate, n0, rho, dt, sign) -> np.ndarray:
    """Error-compensating source (ECS) of Khayyer & Gotoh (2011), in the sign convention of the
    higher-order source s rho/(n0 dt) (Dn/Dt)* (s = ``sign``, the ppe_source_sign of the options):

        ecs_i = s rho/(n0 dt) [|e_i| (Dn/Dt)_i + |(Dn/Dt)_i| e_i],   e_i = (n_i - n0)/n0,

    with ``nd`` = n_i (Eq. 8) and ``rate`` = (Dn/Dt)_i (the Dn/Dt kernel of the chosen source) at
    the state k, the positions and velocities at the start of the step. It is the paper's
    |(n^k - n0)/n0| rho/(n0 dt) (Dn/Dt)^k + |dt/n0 (Dn/Dt)^k| rho/dt^2 (n^k - n0)/n0 (s = 1 there,
    the sign of its higher-order source), written with one factor; both coefficients, alpha =
    |e_i| and beta = |dt (Dn/Dt)_i / n0|, vanish at rest.

    Sign (derived here). With lap p = s rho/(n0 dt) (R* + E), R* the predicted rate and E the ECS
    in rate units, the correction u = u* - dt/rho grad p changes div u by -dt/rho lap p, so the
    corrected rate Dn/Dt = -n0 div u (continuity) is R* + s (R* + E). With s = -1 (hs-corrected,
    hs-normalised; compression gives positive pressure, like Eq. 10) it is -E: the projection
    leaves the rate -E instead of 0, and each term of E then acts against the error:
    - |(Dn/Dt)_i| e_i gives the rate -|(Dn/Dt)_i| e_i: n moves towards n0 (down where e_i > 0, up
      where e_i < 0) by the fraction beta of its deviation per step. It is the Eq. 10 density
      term rho/dt^2 (n0 - n)/n0 with the dynamic weight beta: s rho/(n0 dt) |(Dn/Dt)_i| e_i =
      beta rho/dt^2 (n0 - n_i)/n0, negative (positive pressure) in a compressed region.
    - |e_i| (Dn/Dt)_i gives the rate -alpha (Dn/Dt)_i: it reverses the fraction alpha of the rate
      left at the start of the step, so that the two steps together change n by (1 - alpha) dt
      (Dn/Dt)_i instead of dt (Dn/Dt)_i, pushing Dn/Dt towards 0 over the pair of steps.
    Together E = 2 e_i (Dn/Dt)_i when n moves away from n0 (e_i and the rate of one sign) and
    E = 0 when it is returning. An earlier NumPy prototype of mpsval used the same total rate
    R* + |e_i| (Dn/Dt)_i + |(Dn/Dt)_i| e_i in units of s rho/(n0 dt). With the printed sign s = +1
    (ppe_source = hs) the corrected rate is 2 R* + E: the ECS inherits Eq. 26's reversal."""
    nd = float_vector("nd", nd)
    rate = float_array("rate", rate, nd.shape)
    sign = float(sign)
    if sign not in (1.0, -1.0):
        raise ValueError(f"sign must be +1 or -1 (the sign of the higher-order source), got {sign!r}")
    return _api.api_error_compensating_source(nd=nd, rate=rate, n0=positive("n0", n0), rho=positive("rho", rho),
                                              dt=positive("dt", dt), source_sign=sign, n=nd.size)


def surface_asymmetry(pos, nbrs: Neighbours, re, n0) -> np.ndarray:
    """Asymmetry vector F_i = (1/n0) sum_j w_ij (r_j - r_i)/r_ij over every neighbour within re,
    ``(n, dim)``: zero where the neighbourhood is centrally symmetric, pointing into the fluid at a
    free surface (the particle-distribution criterion, see mps_surface_asymmetry)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    asymmetry, info = _api.api_surface_asymmetry(pos=pos.T, re=re, n0=positive("n0", n0), **_csr(nbrs))
    _check_info("surface_asymmetry", info)
    return asymmetry.T


def lattice_surface_asymmetry(dim: int, re_over_l0: float) -> float:
    """|F_flat|: the asymmetry |F_i| of a particle on a flat free surface of the square/cubic
    lattice (neighbours 0 < r < re with last coordinate <= 0): the reference of
    :func:`ppe_roles_asymmetric` (0.2807 in 2-D at re = 2.1 l0)."""
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    flat, info = _api.api_lattice_surface_asymmetry(dim=dim, re_over_l0=positive("re_over_l0", re_over_l0))
    _check_info("lattice_surface_asymmetry", info)
    return float(flat)


def ppe_roles_asymmetric(particle_kind, nd, n0, beta, asymmetry, asymmetry_flat, ratio) -> np.ndarray:
    """PPE roles with the particle-distribution criterion (after Khayyer, Gotoh & Shao 2009):
    dummy -> excluded; n* < beta n0 and (|F_i| > ratio |F_flat| or no neighbour within re, n* = 0)
    -> Dirichlet (free surface); else unknown. ``asymmetry`` = |F_i| from
    :func:`surface_asymmetry` at the number-density radius, ``asymmetry_flat`` from
    :func:`lattice_surface_asymmetry` at the same re/l0."""
    nd = float_vector("nd", nd)
    n = nd.size
    particle_kind = _kinds(particle_kind, n)
    asymmetry = float_array("asymmetry", asymmetry, (n,))
    if n and asymmetry.min() < 0.0:
        raise ValueError("asymmetry must be the magnitude |F_i| >= 0")
    ratio = float(ratio)
    if not 0.0 < ratio <= 1.0:
        raise ValueError(f"ratio must lie in (0, 1], got {ratio!r}")
    return _api.api_ppe_roles_asymmetric(particle_kind=particle_kind, nd=nd, n0=positive("n0", n0),
                                         beta=positive("beta", beta), asymmetry=asymmetry,
                                         asymmetry_flat=positive("asymmetry_flat", asymmetry_flat), ratio=ratio, n=n)
def space_potential_receivers(pos, role, nbrs: Neighbours, re) -> np.ndarray:
    """1 for the particles that get the space-potential term (Dirichlet particles and unknowns
    with a Dirichlet neighbour within re), else 0, int64 (see mps_free_surface_stabilisation)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n = pos.shape[0]
    role = int_array("role", role, (n,))
    if n and (role.min() < ROLE_UNKNOWN or role.max() > ROLE_EXCLUDED):
        raise ValueError("role must be 0 (unknown), 1 (Dirichlet) or 2 (excluded)")
    receives, info = _api.api_space_potential_receivers(pos=pos.T, role=role, re=re, **_csr(nbrs))
    _check_info("space_potential_receivers", info)
    return receives


def space_potential_gradient(pos, p, receives, nbrs: Neighbours, re, n0, gradient: str, p_s=0.0) -> np.ndarray:
    """The space-potential term to add to the pressure gradient of the form ``gradient`` (a value of
    the gradient option): the void of each receiving particle's support filled with particles at the
    atmospheric pressure p_s (derived in mps_free_surface_stabilisation)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n = pos.shape[0]
    if gradient not in GRADIENT_PAIR_FACTORS:
        raise ValueError(f"gradient = {gradient!r}; choose one of {', '.join(GRADIENT_PAIR_FACTORS)}")
    own_weight, minimum_weight = GRADIENT_PAIR_FACTORS[gradient]
    receives = int_array("receives", receives, (n,))
    if n and (receives.min() < 0 or receives.max() > 1):
        raise ValueError("receives must be 0 or 1")
    p_s = float(p_s)
    if not np.isfinite(p_s):
        raise ValueError(f"p_s must be finite, got {p_s!r}")
    term, info = _api.api_space_potential_gradient(pos=pos.T, p=float_array("p", p, (n,)), receives=receives, re=re,
                                                   n0=positive("n0", n0), own_weight=own_weight,
                                                   minimum_weight=minimum_weight, p_s=p_s, **_csr(nbrs))
    _check_info("space_potential_gradient", info)
    return term.T
def gradient_difference(pos, p, nbrs: Neighbours, re, n0) -> np.ndarray:
    """First-order consistent gradient: Eq. 4 with p-hat_i = p_i, Ds/n0 sum_j (p_j - p_i) w_ij
    r_ij/r_ij^2 (see mps_operators); exact for linear p with the gradient correction."""
    return _pressure_gradient(_api.api_gradient_difference, "gradient_difference", pos, p, nbrs, re, n0)


def gradient_correction_matrices(pos, nbrs: Neighbours, re, n0, min_eigenvalue_ratio) -> tuple[np.ndarray, np.ndarray]:
    """The corrective matrices C_i = [sum_j w_ij r_ij (x) r_ij / r_ij^2]^-1 of the gradient
    correction (Khayyer & Gotoh 2011) as an ``(n, dim, dim)`` array, and the ``(n,)`` mask of the
    particles whose M_i was inverted; the others, where the smallest eigenvalue of M_i is not above
    ``min_eigenvalue_ratio`` times its largest, get the lattice value C_i = (Ds/n0) I, the
    uncorrected gradient (see mps_gradient_correction)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    ratio = float(min_eigenvalue_ratio)
    if not 0.0 < ratio < 1.0:
        raise ValueError(f"min_eigenvalue_ratio must lie in (0, 1), got {min_eigenvalue_ratio!r}")
    c, inverted, info = _api.api_gradient_correction_matrices(pos=pos.T, re=re, n0=positive("n0", n0), min_ratio=ratio,
                                                              **_csr(nbrs))
    _check_info("gradient_correction_matrices", info)
    return c.T, inverted.astype(bool)


def corrected_gradient(grad, matrices, n0) -> np.ndarray:
    """A pressure gradient of this module (``(n, dim)``, computed with the lattice n0) with its
    factor Ds/n0 replaced by the corrective matrices of :func:`gradient_correction_matrices` over the
    same neighbours and radius: (n0/Ds) C_i grad_i = C_i sum_j f_ij w_ij r_ij/r_ij^2."""
    if not isinstance(matrices, np.ndarray) or matrices.ndim != 3 or matrices.shape[1] != matrices.shape[2] \
            or matrices.shape[1] not in (2, 3):
        raise ValueError("matrices must be an (n, dim, dim) numpy.ndarray with dim 2 or 3")
    matrices = float_array("matrices", matrices, matrices.shape)
    grad = float_array("grad", grad, matrices.shape[:2])
    corrected = _api.api_corrected_gradient(c=matrices.T, n0=positive("n0", n0), grad=grad.T)
    return corrected.T
# --- the higher-order Laplacian (HL) of Khayyer & Gotoh (2010) ---------------------------------

def _dimension(dim) -> int:
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim!r}")
    return int(dim)


def hl_coefficient(dim: int, n0) -> float:
    """The published HL constant C = (5 - D)/n0 of the pair weight C re/r^3 (see mps_laplacian_hl)."""
    coefficient, info = _api.api_hl_coefficient(dim=_dimension(dim), n0=positive("n0", n0))
    _check_info("hl_coefficient", info)
    return float(coefficient)


def hl_normalised_coefficient(dim: int, re, sum_inv_r) -> float:
    """The HL constant C = 2D/(re sum_lattice 1/r) that makes C sum_j re/r^3 (phi_j - phi_i) exact for
    quadratic fields on the reference lattice; ``sum_inv_r`` from :func:`lattice_inverse_distance_sum`
    for the same re/l0 and l0."""
    coefficient, info = _api.api_hl_normalised_coefficient(dim=_dimension(dim), re=positive("re", re),
                                                           sum_inv_r=positive("sum_inv_r", sum_inv_r))
    _check_info("hl_normalised_coefficient", info)
    return float(coefficient)


def laplacian_hl(pos, phi, nbrs: Neighbours, re, coefficient) -> np.ndarray:
    """HL Laplacian of a scalar, C sum_j (phi_j - phi_i) re/r_ij^3 (Khayyer & Gotoh 2010 with the
    kernel of Eq. 9), C from :func:`hl_coefficient` or :func:`hl_normalised_coefficient`."""
    pos, re = _operator_inputs(pos, nbrs, re)
    phi = float_array("phi", phi, (pos.shape[0],))
    lap, info = _api.api_laplacian_hl(pos=pos.T, phi=phi, re=re, coefficient=positive("coefficient", coefficient),
                                      **_csr(nbrs))
    _check_info("laplacian_hl", info)
    return lap


def laplacian_matrix_hl(pos, role, p, nbrs: Neighbours, re, coefficient) -> tuple[sp.csr_matrix, np.ndarray]:
    """:func:`laplacian_matrix` with the HL pair weights C re/r_ij^3 in place of 2Ds/(n0 lambda) w_ij
    (the same assembly routine, fill_weighted_laplacian_matrix); the Dirichlet part is
    ``C sum_{j Dirichlet} re/r_ij^3 p_j``."""
    return _laplacian_matrix(_api.api_fill_laplacian_matrix_hl, "fill_laplacian_matrix_hl", pos, role, p, nbrs, re,
                             {"coefficient": positive("coefficient", coefficient)})


def neumann_wall_term_hl(pos, particle_kind, gravity, rho, nbrs: Neighbours, re, coefficient) -> np.ndarray:
    """:func:`neumann_wall_term` for the HL rows: C sum_{j solid} re/r_ij^3 rho g_j.(r_j - r_i) for
    every fluid particle, 0 at solid particles."""
    pos, re = _operator_inputs(pos, nbrs, re)
    n, dim = pos.shape
    term, info = _api.api_neumann_wall_term_hl(pos=pos.T, particle_kind=_kinds(particle_kind, n),
                                               gravity=_gravity(gravity, n, dim), rho=positive("rho", rho), re=re,
                                               coefficient=positive("coefficient", coefficient), **_csr(nbrs))
    _check_info("neumann_wall_term_hl", info)
    return term


# --- free-surface stabilisation by virtual surface particles (after Shibata et al. 2015) --------

def _surface_flags(surface, n) -> np.ndarray:
    surface = int_array("surface", surface, (n,))
    if n and (surface.min() < 0 or surface.max() > 1):
        raise ValueError("surface must be 0 or 1")
    return surface


def void_weight(pos, surface, nbrs: Neighbours, re, lattice_sum) -> np.ndarray:
    """W_void,i = max(lattice_sum - sum_j w_ij, 0) over every neighbour within re for the surface rows
    (``surface`` = 1), else 0: the Eq. 9 weight sum of the virtual particles that fill the void of a
    surface row's support on the reference lattice, ``lattice_sum`` = n0 at the same re and l0
    (derived in mps_virtual_surface)."""
    pos, re = _operator_inputs(pos, nbrs, re)
    void, info = _api.api_void_weight(pos=pos.T, surface=_surface_flags(surface, pos.shape[0]), re=re,
                                      lattice_sum=positive("lattice_sum", lattice_sum), **_csr(nbrs))
    _check_info("void_weight", info)
    return void


def void_weight_hl(pos, surface, nbrs: Neighbours, re, lattice_sum) -> np.ndarray:
    """:func:`void_weight` with the HL pair weights re/r_ij^3, ``lattice_sum`` from
    :func:`lattice_hl_weight_sum` at the same re/l0 and l0."""
    pos, re = _operator_inputs(pos, nbrs, re)
    void, info = _api.api_void_weight_hl(pos=pos.T, surface=_surface_flags(surface, pos.shape[0]), re=re,
                                         lattice_sum=positive("lattice_sum", lattice_sum), **_csr(nbrs))
    _check_info("void_weight_hl", info)
    return void


def lattice_hl_weight_sum(dim: int, re_over_l0: float, l0: float = 1.0) -> float:
    """S_HL = sum re/r^3 over the points 0 < r < re of the square/cubic lattice of spacing l0: the
    lattice sum of the HL pair weight, the reference of :func:`void_weight_hl`."""
    total, info = _api.api_lattice_hl_weight_sum(dim=_dimension(dim), re_over_l0=positive("re_over_l0", re_over_l0),
                                                 l0=positive("l0", l0))
    _check_info("lattice_hl_weight_sum", info)
    return float(total)


def lattice_surface_void_density(dim: int, re_over_l0: float) -> float:
    """V_flat = sum w(r) over the lattice points 0 < r < re whose last coordinate is > 0: the number
    density of the virtual particles above a particle on a flat lattice surface (n0 minus its number
    density; 2.120 in 2-D at re = 2.1 l0), the flat-surface estimate that completes the number density
    of every surface row (see mps_virtual_surface)."""
    flat, info = _api.api_lattice_surface_void_density(dim=_dimension(dim),
                                                       re_over_l0=positive("re_over_l0", re_over_l0))
    _check_info("lattice_surface_void_density", info)
    return float(flat)


def virtual_number_density(surface, nd, n0, void_flat) -> np.ndarray:
    """V_i = min(V_flat, max(n0 - n*_i, 0)) at the surface rows (``surface`` = 1), else 0: the number
    density of the virtual particles that complete n*_i (``nd``, Eq. 8 at re_n) for the density-error
    source, ``void_flat`` from :func:`lattice_surface_void_density` at the same re/l0 (the deficit
    bounds it, see mps_virtual_surface)."""
    nd = float_vector("nd", nd)
    return _api.api_virtual_number_density(surface=_surface_flags(surface, nd.size), nd=nd, n0=positive("n0", n0),
                                           flat=positive("void_flat", void_flat), n=nd.size)


class CsrMatrix:
    """A square or rectangular scipy CSR matrix with its arrays as the sparse kernels take them
    (int64 offsets and columns, float64 values, all contiguous), converted and checked once for
    the many products of a solve: the kernels check only the sizes and the offsets' end points."""

    def __init__(self, matrix):
        matrix = sp.csr_matrix(matrix)
        self.shape = matrix.shape
        self.row_ptr = np.ascontiguousarray(matrix.indptr, dtype=np.int64)
        self.col = np.ascontiguousarray(matrix.indices, dtype=np.int64)
        self.val = np.ascontiguousarray(matrix.data, dtype=np.float64)
        if self.row_ptr.size != self.shape[0] + 1 or self.row_ptr[0] != 0 or self.row_ptr[-1] != self.val.size \
                or np.any(np.diff(self.row_ptr) < 0):
            raise ValueError("CsrMatrix: the row offsets must rise from 0 to the number of stored entries")
        if self.col.size != self.val.size or (self.col.size and (self.col.min() < 0 or self.col.max() >= self.shape[1])):
            raise ValueError(f"CsrMatrix: a column index lies outside 0..{self.shape[1] - 1}")
        if not np.isfinite(self.val).all():
            raise ValueError("CsrMatrix: the matrix holds NaN or Inf")

    def _common(self) -> dict:
        return {"nrow": self.shape[0], "nnz": self.val.size, "row_ptr": self.row_ptr, "val": self.val}


def csr_matvec(matrix: CsrMatrix, x) -> np.ndarray:
    """A x, each row summed in its stored order on one thread: equal bit for bit to scipy's
    product and the same at any thread count (mps_sparse)."""
    x = float_array("x", x, (matrix.shape[1],))
    y, info = _api.api_csr_matvec(ncol=matrix.shape[1], col=matrix.col, x=x, **matrix._common())
    _check_info("csr_matvec", info)
    return y


def csr_l1_inverse(matrix: CsrMatrix) -> np.ndarray:
    """1 / sum_j |a_ij| per row (0 for an empty row): the l1 diagonal of :func:`l1_jacobi`."""
    inverse, info = _api.api_csr_l1_inverse(**matrix._common())
    _check_info("csr_l1_inverse", info)
    return inverse


def l1_jacobi(matrix: CsrMatrix, inverse, b, x, sweeps: int) -> np.ndarray:
    """``sweeps`` l1-Jacobi iterations x <- x + D_l1^-1 (b - A x) from ``x`` (Baker, Falgout, Kolev
    & Yang 2011), on a new array: a smoother that threads without colouring (mps_sparse)."""
    n = matrix.shape[0]
    if matrix.shape[1] != n:
        raise ValueError(f"l1_jacobi needs a square matrix, got shape {matrix.shape}")
    if isinstance(sweeps, bool) or int(sweeps) != sweeps or sweeps < 0:
        raise ValueError(f"sweeps must be a non-negative integer, got {sweeps!r}")
    out = np.array(float_array("x", x, (n,)), dtype=np.float64, order="C", copy=True)
    info = _api.api_l1_jacobi(col=matrix.col, inverse=float_array("inverse", inverse, (n,)),
                              b=float_array("b", b, (n,)), sweeps=int(sweeps), x=out, **matrix._common())
    _check_info("l1_jacobi", info)
    return out
