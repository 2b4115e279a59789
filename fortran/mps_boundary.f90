!> Free-surface detection and the roles of particles in the PPE.
module mps_boundary
  use mps_kinds, only: dp, i8, info_ok, info_coincident
  use mps_ppe, only: role_unknown, role_dirichlet, role_excluded
  implicit none
  private

  !> particle kinds, as stored in the run archive
  integer(i8), parameter, public :: kind_fluid = 0_i8, kind_wall = 1_i8, kind_dummy = 2_i8

  public :: ppe_role, ppe_role_counted, collision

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
  !> du_i = -(1 + e)/2 v e_ij from a fluid neighbour (equal masses) and -(1 + e) v e_ij from a fixed
  !> wall or dummy particle. Gathered over j for every i at once (Jacobi form).
  subroutine collision(dim, n, pos, u, particle_kind, nnz, offsets, indices, distance, restitution, du, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), distance, restitution
    integer(i8), intent(in) :: particle_kind(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: du(dim, n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(dim), r, normal(dim), approach, share

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, normal, approach, share) reduction(max:info)
    do i = 1_i8, n
      du(:, i) = 0.0_dp
      if (particle_kind(i) /= kind_fluid) cycle
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        rij = pos(:, j) - pos(:, i)
        r = sqrt(sum(rij * rij))
        if (r >= distance) cycle
        if (r == 0.0_dp) then
          info = info_coincident
          cycle
        end if
        normal = rij / r
        approach = sum((u(:, i) - u(:, j)) * normal)
        if (approach <= 0.0_dp) cycle
        share = 0.5_dp
        if (particle_kind(j) /= kind_fluid) share = 1.0_dp
        du(:, i) = du(:, i) - share * (1.0_dp + restitution) * approach * normal
      end do
    end do
    !$omp end parallel do
  end subroutine collision

end module mps_boundary
