!> The higher-order Laplacian (HL) of Khayyer & Gotoh (2010) with the kernel of Eq. 9: its two
!> constants and the scalar operator. Its pair weight re/r^3 is mps_weight's pair_weight of form
!> pair_weight_hl, which the PPE matrix (mps_ppe: assemble_weighted_laplacian_matrix) and the
!> Neumann wall term (mps_boundary: neumann_wall_term_weighted) take in place of w_ij so that the
!> known wall part of a row is weighted as the row itself.
!>
!> HL is the divergence of the kernel gradient,
!> <lap phi>_i = 1/n0 sum_j (phi_j - phi_i) (d2w/dr2 + (D - 3)/r dw/dr) at r = r_ij:
!> d2w/dr2 - (1/r) dw/dr in 2-D as Khayyer & Gotoh (2010) print it; in 3-D the 1/r term vanishes
!> (the 3-D form here follows from the D-dependent expression; Khayyer & Gotoh's 3-D paper was not
!> at hand). For w = re/r - 1, dw/dr = -re/r^2 and d2w/dr2 = 2 re/r^3, so every pair carries re/r^3
!> times a constant C: C = (5 - D)/n0 as published, or C = 2D/(re sum_lattice 1/r), which makes the
!> sum exact for a quadratic field on the reference lattice (a variant, derived here: for
!> phi = x_a H_ab x_b / 2 the pair sum is sum_j re/r^3 r_a r_b H_ab / 2 = re tr(H) sum_lattice 1/r
!> / (2D), the lattice's cubic symmetry leaving only a = b, each a sharing sum r_a^2/r^3 equally).
!> In the continuum sum 1/r -> D n0/re, so the published C exceeds the consistent one by
!> (5 - D)/2: 1.5 in 2-D, 1 in 3-D, and the finite lattice adds its own factor.
module mps_laplacian_hl
  use mps_kinds, only: dp, i8, max_dim, info_ok, info_bad_dim
  use mps_operators, only: pair_in_support
  use mps_weight, only: pair_weight, pair_weight_hl
  implicit none
  private

  public :: hl_coefficient, hl_normalised_coefficient, laplacian_hl

contains

  !> The published HL constant C = (5 - D)/n0 (Khayyer & Gotoh 2010 with w = re/r - 1: the pair
  !> weight (d2w/dr2 + (D - 3)/r dw/dr)/n0 = (5 - D) re/(n0 r^3)).
  pure subroutine hl_coefficient(dim, n0, coefficient, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: n0
    real(dp), intent(out) :: coefficient
    integer(i8), intent(out) :: info
    coefficient = 0.0_dp
    info = info_bad_dim
    if (dim /= 2_i8 .and. dim /= 3_i8) return
    info = info_ok
    coefficient = real(5_i8 - dim, dp) / n0
  end subroutine hl_coefficient

  !> The lattice-normalised HL constant (a variant, derived here, see the module comment):
  !> C = 2D / (re sum_lattice 1/r), sum_inv_r from lattice_inverse_distance_sum at the same re.
  pure subroutine hl_normalised_coefficient(dim, re, sum_inv_r, coefficient, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re, sum_inv_r
    real(dp), intent(out) :: coefficient
    integer(i8), intent(out) :: info
    coefficient = 0.0_dp
    info = info_bad_dim
    if (dim /= 2_i8 .and. dim /= 3_i8) return
    info = info_ok
    coefficient = 2.0_dp * real(dim, dp) / (re * sum_inv_r)
  end subroutine hl_normalised_coefficient

  !> HL Laplacian of a scalar, <lap phi>_i = C sum_j (phi_j - phi_i) re / r_ij^3 over 0 < r_ij < re
  !> (Khayyer & Gotoh 2010 with w = re/r - 1), C from hl_coefficient or hl_normalised_coefficient.
  subroutine laplacian_hl(dim, n, pos, phi, nnz, offsets, indices, re, coefficient, lap, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), phi(n), re, coefficient
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: lap(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, acc
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, acc, inside) reduction(max:info)
    do i = 1_i8, n
      acc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        acc = acc + (phi(j) - phi(i)) * pair_weight(pair_weight_hl, r, re)
      end do
      lap(i) = coefficient * acc
    end do
    !$omp end parallel do
  end subroutine laplacian_hl

end module mps_laplacian_hl
