!> Free-surface detection and the roles of particles in the PPE.
module mps_boundary
  use mps_kinds, only: dp, i8, max_dim, info_ok, info_coincident
  use mps_ppe, only: role_unknown, role_dirichlet, role_excluded
  use mps_operators, only: pair_in_support, pair_vector
  use mps_weight, only: weight, pair_weight, pair_weight_kernel
  implicit none
  private

  !> particle kinds, as stored in the run archive
  integer(i8), parameter, public :: kind_fluid = 0_i8, kind_wall = 1_i8, kind_dummy = 2_i8

  public :: ppe_role, ppe_role_counted, collision, neumann_wall_term, neumann_wall_term_weighted, solid_pressure

contains

  !> PPE role of a particle: dummy particles are excluded; fluid and wall particles whose number
  !> density n*_i is below beta n0 are free-surface particles with the Dirichlet condition p = 0
  !> (Koshizuka & Oka 1996, used in Gotoh & Khayyer 2008 Sec. 2); the rest are unknowns.
  elemental function ppe_role(particle_kind, nd, n0, beta) result(role)
    integer(i8), intent(in) :: particle_kind
    real(dp), intent(in) :: nd, n0, beta
    integer(i8) :: role
    if (particle_kind == kind_dummy) then
      role = role_excluded
    else if (nd < beta * n0) then
      role = role_dirichlet
    else
      role = role_unknown
    end if
  end function ppe_role

  !> PPE role with the neighbour-count criterion of Tanaka & Masunaga (2010): a fluid or wall
  !> particle is a free-surface (Dirichlet) particle only if n*_i < beta n0 AND its neighbour count
  !> N_i < count_ratio N0 (N_i from neighbour_count within the number-density radius, N0 the same
  !> count on the reference lattice; Tanaka & Masunaga use count_ratio = 0.85). A sheared interior
  !> particle whose number density dips below beta n0 keeps its neighbours and stays an unknown.
  !> Dummy particles are excluded as in ppe_role.
  elemental function ppe_role_counted(particle_kind, nd, n0, beta, count, count0, count_ratio) result(role)
    integer(i8), intent(in) :: particle_kind, count, count0
    real(dp), intent(in) :: nd, n0, beta, count_ratio
    integer(i8) :: role
    role = ppe_role(particle_kind, nd, n0, beta)
    if (role == role_dirichlet .and. real(count, dp) >= count_ratio * real(count0, dp)) role = role_unknown
  end function ppe_role_counted

  !> Collision model of the original MPS codes (Koshizuka & Oka 1996 family; not in Gotoh &
  !> Khayyer 2008): a fluid particle i approaching a neighbour j closer than `distance`, with
  !> normal approach speed v = (u_i - u_j) . e_ij > 0 (e_ij = (r_j - r_i)/r_ij), receives
  !> du_i = -(1 + e)/2 v e_ij from a fluid neighbour (equal masses) and -(1 + e) v e_ij from a wall
  !> or dummy particle, which does not give way (of infinite mass; a moving wall's u_j is its
  !> prescribed velocity, so v is the approach speed relative to the wall). Gathered over j for
  !> every i at once (Jacobi form).
  subroutine collision(dim, n, pos, u, particle_kind, nnz, offsets, indices, distance, restitution, du, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), distance, restitution
    integer(i8), intent(in) :: particle_kind(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: du(dim, n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, normal(dim), approach, share

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, normal, approach, share) reduction(max:info)
    do i = 1_i8, n
      du(:, i) = 0.0_dp
      if (particle_kind(i) /= kind_fluid) cycle
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_vector(dim, n, pos, i, j, rij, r)
        if (r >= distance) cycle
        if (r == 0.0_dp) then
          info = info_coincident
          cycle
        end if
        normal = rij(:dim) / r
        approach = sum((u(:, i) - u(:, j)) * normal)
        if (approach <= 0.0_dp) cycle
        share = 0.5_dp
        if (particle_kind(j) /= kind_fluid) share = 1.0_dp
        du(:, i) = du(:, i) - share * (1.0_dp + restitution) * approach * normal
      end do
    end do
    !$omp end parallel do
  end subroutine collision

  !> Neumann wall treatment (not in Gotoh & Khayyer 2008): wall and dummy particles
  !> leave the PPE and each solid neighbour j of a fluid row i contributes the known difference
  !> p_j - p_i = rho g_j . (r_j - r_i) of a hydrostatic wall layer (dp/dn = rho g . n at a fixed wall)
  !> to the Eq. 6 row: term_i = 2 Ds/(n0 lambda) sum_{j solid} w_ij rho g_j . (r_j - r_i), to be
  !> subtracted from the right-hand side of row i (0 for solid particles). gravity(:, j) is g_j of
  !> each particle: g at a fixed solid, g - a_j at a wall accelerating with a_j (derived here from
  !> the momentum equation at the wall: dp/dn = rho (g - a_wall) . n).
  subroutine neumann_wall_term(dim, n, pos, particle_kind, gravity, rho, nnz, offsets, indices, re, n0, lambda, &
                               term, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), gravity(dim, n), rho, re, n0, lambda
    integer(i8), intent(in) :: particle_kind(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: term(n)
    integer(i8), intent(out) :: info
    call neumann_wall_term_weighted(dim, n, pos, particle_kind, gravity, rho, nnz, offsets, indices, re, &
                                    pair_weight_kernel, 2.0_dp * real(dim, dp) / (n0 * lambda), term, info)
  end subroutine neumann_wall_term

  !> The Neumann wall term of a Laplacian row with the pair weight f_ij of the matrix
  !> (mps_weight's pair_weight of weight_form: pair_weight_kernel, w_ij, for Eq. 6; pair_weight_hl,
  !> re/r_ij^3, for HL) and its constant C:
  !> term_i = C sum_{j solid} f_ij rho g_j . (r_j - r_i) for fluid i, 0 for solid i (g_j as in
  !> neumann_wall_term). With the weight and
  !> C of the matrix, a hydrostatic field satisfies the fluid rows exactly as it satisfies the
  !> Laplacian over all particles.
  subroutine neumann_wall_term_weighted(dim, n, pos, particle_kind, gravity, rho, nnz, offsets, indices, re, &
                                        weight_form, coefficient, term, info)
    integer(i8), intent(in) :: dim, n, nnz, weight_form
    real(dp), intent(in) :: pos(dim, n), gravity(dim, n), rho, re, coefficient
    integer(i8), intent(in) :: particle_kind(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: term(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, acc
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, acc, inside) reduction(max:info)
    do i = 1_i8, n
      acc = 0.0_dp
      if (particle_kind(i) == kind_fluid) then
        do k = offsets(i - 1_i8) + 1_i8, offsets(i)
          j = indices(k) + 1_i8
          if (particle_kind(j) == kind_fluid) cycle
          call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
          if (inside) acc = acc + pair_weight(weight_form, r, re) * rho * sum(gravity(:, j) * rij(:dim))
        end do
      end if
      term(i) = coefficient * acc
    end do
    !$omp end parallel do
  end subroutine neumann_wall_term_weighted

  !> Pressure of the solid (wall and dummy) particles by hydrostatic extrapolation from the
  !> fluid: p_i = sum_{j fluid} w_ij (p_j + rho g_i . (r_i - r_j)) / sum_{j fluid} w_ij (0 without a
  !> fluid neighbour), exact for a hydrostatic field; fluid particles keep p_i. g_i = gravity(:, i)
  !> as in neumann_wall_term (g - a_i at an accelerating wall).
  subroutine solid_pressure(dim, n, pos, p, particle_kind, gravity, rho, nnz, offsets, indices, re, p_out, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), gravity(dim, n), rho, re
    integer(i8), intent(in) :: particle_kind(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: p_out(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, w, total, acc
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, w, total, acc, inside) reduction(max:info)
    do i = 1_i8, n
      if (particle_kind(i) == kind_fluid) then
        p_out(i) = p(i)
        cycle
      end if
      total = 0.0_dp
      acc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        if (particle_kind(j) /= kind_fluid) cycle
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        w = weight(r, re)
        total = total + w
        acc = acc + w * (p(j) - rho * sum(gravity(:, i) * rij(:dim)))
      end do
      p_out(i) = 0.0_dp
      if (total > 0.0_dp) p_out(i) = acc / total
    end do
    !$omp end parallel do
  end subroutine solid_pressure

end module mps_boundary
