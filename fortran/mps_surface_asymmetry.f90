!> The particle-distribution (asymmetry) free-surface criterion (after Khayyer, Gotoh &
!> Shao 2009, Applied Ocean Research 31, 111-131): a particle whose number density is low is a
!> free-surface particle only if its neighbours also lie to one side of it.
module mps_surface_asymmetry
  use mps_kinds, only: dp, i8, info_ok
  use mps_weight, only: weight, reference_lattice, lattice_points
  use mps_operators, only: direction_sum
  use mps_ppe, only: role_unknown, role_dirichlet
  use mps_boundary, only: ppe_role
  implicit none
  private

  public :: surface_asymmetry, lattice_surface_asymmetry, ppe_role_asymmetric

contains

  !> Asymmetry vector F_i = (1/n0) sum_j w(r_ij) (r_j - r_i)/r_ij over every neighbour within re
  !> (fluid, wall and dummy, as in the number density of Eq. 8): the kernel-weighted mean
  !> direction of the neighbours. Zero wherever the neighbourhood is centrally symmetric (any
  !> affinely deformed lattice: the pairs j and its mirror image cancel); at a free surface it
  !> points into the fluid.
  subroutine surface_asymmetry(dim, n, pos, nnz, offsets, indices, re, n0, asymmetry, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: asymmetry(dim, n)
    integer(i8), intent(out) :: info
    call direction_sum(dim, n, pos, nnz, offsets, indices, re, 1_i8, 1.0_dp / n0, asymmetry, info)
  end subroutine surface_asymmetry

  !> |F_flat| = |sum w(r) r_vec/r| / n0 over the points 0 < r < re of the square (dim = 2) or
  !> cubic (dim = 3) lattice whose last coordinate is <= 0: the asymmetry of a particle on a flat
  !> free surface of the reference lattice (its own surface row included, the half-space above
  !> it empty). Derived here; the reference of ppe_role_asymmetric. Independent of l0.
  pure subroutine lattice_surface_asymmetry(dim, re_over_l0, flat, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0
    real(dp), intent(out) :: flat
    integer(i8), intent(out) :: info
    real(dp), allocatable :: points(:, :)
    integer(i8) :: m, k
    real(dp) :: n0, lambda, r, total(dim)

    flat = 0.0_dp
    call reference_lattice(dim, re_over_l0, 1.0_dp, n0, lambda, info)
    if (info /= info_ok) return
    call lattice_points(dim, re_over_l0, points, m, info)
    total = 0.0_dp
    do k = 1_i8, m
      if (points(dim, k) > 0.0_dp) cycle
      r = sqrt(sum(points(:, k) * points(:, k)))
      total = total + weight(r, re_over_l0) / r * points(:, k)
    end do
    flat = sqrt(sum(total * total)) / n0
  end subroutine lattice_surface_asymmetry

  !> PPE role with the particle-distribution criterion: a fluid or wall particle is a free-surface
  !> (Dirichlet) particle only if n*_i < beta n0 AND |F_i| > ratio |F_flat| (asymmetry = |F_i|
  !> from surface_asymmetry within the number-density radius, asymmetry_flat = |F_flat| from
  !> lattice_surface_asymmetry at the same re/l0), or if it has no neighbour within re (n*_i = 0:
  !> F_i has no direction to measure). A sheared interior particle whose number density dips
  !> below beta n0 keeps a symmetric neighbourhood and stays an unknown. Dummies are excluded.
  elemental function ppe_role_asymmetric(particle_kind, nd, n0, beta, asymmetry, asymmetry_flat, ratio) result(role)
    integer(i8), intent(in) :: particle_kind
    real(dp), intent(in) :: nd, n0, beta, asymmetry, asymmetry_flat, ratio
    integer(i8) :: role
    role = ppe_role(particle_kind, nd, n0, beta)
    if (role == role_dirichlet .and. nd > 0.0_dp .and. asymmetry <= ratio * asymmetry_flat) role = role_unknown
  end function ppe_role_asymmetric

end module mps_surface_asymmetry
