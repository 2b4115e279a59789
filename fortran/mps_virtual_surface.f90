!> Free-surface stabilisation by virtual surface particles (after Shibata, Masaie, Kondo,
!> Murotani & Koshizuka 2015, Comput. Part. Mech. 2, 91-108). What is public of that paper here is
!> its abstract: the free-surface condition of the PPE is put on virtual particles assumed over the
!> surface, whose pressure is known, instead of on the surface particles. Its formulas were not
!> available; the form below is derived here and none of it is taken from the paper.
!>
!> The free-surface particles (the chosen criterion's Dirichlet particles, fluid only) become PPE
!> unknowns, "surface rows". The void of a surface row's support is taken to be filled with
!> virtual particles on the reference lattice at the atmospheric pressure 0:
!> - Laplacian. The row of i with pair weights c f_ij (Eq. 6: f = w of Eq. 9, c = 2D/(lambda n0);
!>   HL: f = re/r^3, c its constant) gains c sum_v f_iv (0 - p_i) over the virtual particles v.
!>   They need not be placed: on the lattice their weight sum is what the row's support lacks,
!>   W_void,i = max(S_f - sum_j f_ij, 0), S_f = sum_lattice f (n0 for Eq. 6), the sum over j taken
!>   over every neighbour within re (fluid, wall and dummy, as the number density counts them). The
!>   row becomes c sum_j f_ij (p_j - p_i) - c W_void,i p_i = source: its diagonal gains -c W_void,i,
!>   its right-hand side nothing (p = 0). Where the present neighbours are on the lattice, a void
!>   completed this way is exactly the lattice's missing part, so a surface row's diagonal is
!>   -c max(sum_j f_ij, S_f) (neighbours left out of the matrix, the dummies of wall_pressure = ppe,
!>   count in the deficit but not in the diagonal).
!> - Source. The density-error terms (Eq. 10 and its weighted form in the higher-order sources, the
!>   n of ECS) see the completed number density n*_i + V_i, V_i the Eq. 9 weight of the virtual
!>   particles within re_n. The flat-surface value V_flat = sum w over the lattice points above a
!>   particle of a flat lattice surface (last coordinate > 0, r < re) is what a particle on a flat
!>   lattice surface lacks, so n* + V_flat = n0 there. V_flat alone (for every surface row) was
!>   tried first and measured unstable (still tank, cmps, dx = H/10 and H/20: particles
!>   left the tank within 0.1 s): the n* < beta n0 criterion also flags particles whose deficit
!>   n0 - n*_i is far smaller than V_flat (the first layer of a disordered surface, 3 % short of n0
!>   against V_flat = 32 % in 2-D at re = 2.1 l0; a surface particle beside a wall that rises above
!>   the water), and the whole V_flat made each of them look compressed by about V_flat - (n0 -
!>   n*_i), a pressure of tens of rho g l0 at dt = 1e-3 s. So the void is taken no larger than the
!>   deficit: V_i = min(V_flat, max(n0 - n*_i, 0)) (virtual_number_density). On a flat lattice
!>   surface V_i = V_flat; where the deficit is smaller the completed density is n0 (no density
!>   error) until the particle is compressed beyond n0, when it gets a positive source (on a flat
!>   2-D lattice surface at re = 2.1 l0, a particle whose neighbour has moved towards it from its
!>   lattice point, closer than 0.498 l0: w(r) - w(l0) > V_flat); where the deficit is larger
!>   (a convex corner, a thin sheet, an isolated particle) it stays below n0: a negative source
!>   (suction), which the clipping of negative pressure removes.
!> - Gradient. The virtual particles at p = 0 enter the pressure gradient through the space-potential
!>   term of mps_free_surface_stabilisation with p_s = 0.
module mps_virtual_surface
  use mps_kinds, only: dp, i8, max_dim, info_ok, info_bad_radius
  use mps_weight, only: weight, pair_weight, lattice_points
  use mps_operators, only: pair_in_support
  implicit none
  private

  public :: void_weight, lattice_pair_weight_sum, lattice_surface_void_density, virtual_number_density

contains

  !> The weight sum of the virtual particles in the void of a surface row (derived here, see the
  !> module comment): void_i = max(lattice_sum - sum_j f(r_ij), 0) for surface(i) /= 0, over every
  !> neighbour with 0 < r_ij < re, f = mps_weight's pair_weight of weight_form (pair_weight_kernel, w
  !> of Eq. 9, or pair_weight_hl, re/r^3) and lattice_sum its sum over the reference lattice
  !> at the same re and l0 (n0, or lattice_pair_weight_sum); void_i = 0 for the other particles.
  subroutine void_weight(dim, n, pos, surface, nnz, offsets, indices, re, weight_form, lattice_sum, void, info)
    integer(i8), intent(in) :: dim, n, nnz, weight_form
    real(dp), intent(in) :: pos(dim, n), re, lattice_sum
    integer(i8), intent(in) :: surface(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: void(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, present
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, present, inside) reduction(max:info)
    do i = 1_i8, n
      void(i) = 0.0_dp
      if (surface(i) == 0_i8) cycle
      present = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        present = present + pair_weight(weight_form, r, re)
      end do
      void(i) = max(lattice_sum - present, 0.0_dp)
    end do
    !$omp end parallel do
  end subroutine void_weight

  !> S_f = sum f(r, re) over the points 0 < r < re of the square (dim = 2) or cubic (dim = 3)
  !> lattice of spacing l0 around the origin, re = re_over_l0 l0: the lattice sum of a Laplacian's
  !> pair weight (n0 of Eq. 8 for w; re sum 1/r^3 for the HL weight). The reference of void_weight.
  pure subroutine lattice_pair_weight_sum(dim, re_over_l0, l0, weight_form, total, info)
    integer(i8), intent(in) :: dim, weight_form
    real(dp), intent(in) :: re_over_l0, l0
    real(dp), intent(out) :: total
    integer(i8), intent(out) :: info
    real(dp), allocatable :: points(:, :)
    integer(i8) :: m, k
    real(dp) :: re

    total = 0.0_dp
    call lattice_points(dim, re_over_l0, points, m, info)
    if (info /= info_ok) return
    if (.not. l0 > 0.0_dp) then
      info = info_bad_radius
      return
    end if
    re = re_over_l0 * l0
    do k = 1_i8, m
      total = total + pair_weight(weight_form, l0 * sqrt(sum(points(:, k) * points(:, k))), re)
    end do
  end subroutine lattice_pair_weight_sum

  !> V_flat = sum w(r) (Eq. 9) over the points 0 < r < re of the square (dim = 2) or cubic
  !> (dim = 3) lattice whose last coordinate is > 0: the number density of the virtual particles
  !> above a particle on a flat free surface of the reference lattice, n0 minus that particle's
  !> number density (derived here; the flat-surface estimate of V_i, see the module comment).
  !> Independent of l0.
  pure subroutine lattice_surface_void_density(dim, re_over_l0, flat, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0
    real(dp), intent(out) :: flat
    integer(i8), intent(out) :: info
    real(dp), allocatable :: points(:, :)
    integer(i8) :: m, k

    flat = 0.0_dp
    call lattice_points(dim, re_over_l0, points, m, info)
    if (info /= info_ok) return
    do k = 1_i8, m
      if (points(dim, k) > 0.0_dp) flat = flat + weight(sqrt(sum(points(:, k) * points(:, k))), re_over_l0)
    end do
  end subroutine lattice_surface_void_density

  !> V_i = min(flat, max(n0 - nd, 0)) for a surface row (surface /= 0), else 0: the number density of
  !> the virtual particles that complete the number density nd = n*_i (Eq. 8 at re_n) of a surface
  !> row for the density-error source, flat = V_flat (lattice_surface_void_density) at the same re/l0
  !> (derived here; why the deficit bounds it: see the module comment).
  elemental function virtual_number_density(surface, nd, n0, flat) result(v)
    integer(i8), intent(in) :: surface
    real(dp), intent(in) :: nd, n0, flat
    real(dp) :: v
    v = 0.0_dp
    if (surface /= 0_i8) v = min(flat, max(n0 - nd, 0.0_dp))
  end function virtual_number_density

end module mps_virtual_surface
