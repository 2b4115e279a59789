!> The MPS kernel function and the constants of the reference lattice.
module mps_weight
  use mps_kinds, only: dp, i8, info_ok, info_bad_dim, info_bad_radius
  implicit none
  private

  !> The forms of pair_weight, the pair weight f(r_ij) of a Laplacian row: w of Eq. 9 (Eq. 6) and
  !> re/r^3 (the higher-order Laplacian of mps_laplacian_hl). The PPE assembly, the Neumann wall
  !> term and the void weight take a form rather than a procedure argument, whose indirect call at
  !> every pair the compiler cannot inline; the branch on the form is the same at every pair.
  integer(i8), parameter, public :: pair_weight_kernel = 1_i8, pair_weight_hl = 2_i8

  public :: weight, pair_weight, reference_lattice, lattice_inverse_distance_sum, lattice_neighbour_count, &
            lattice_points

contains

  !> Kernel w(r) = re/r - 1 for 0 <= r < re, else 0 (Gotoh & Khayyer 2008, Eq. 9).
  !> r = 0 gives +Inf, as the formula does; callers never pass i == j.
  elemental function weight(r, re) result(w)
    real(dp), intent(in) :: r, re
    real(dp) :: w
    if (r < re) then
      w = re / r - 1.0_dp
    else
      w = 0.0_dp
    end if
  end function weight

  !> The pair weight f(r) of a Laplacian row for 0 < r < re: w(r) of Eq. 9 (form pair_weight_kernel,
  !> the Eq. 6 Laplacian) or re/r^3 (form pair_weight_hl, the HL of Khayyer & Gotoh 2010 with w of
  !> Eq. 9: mps_laplacian_hl).
  elemental function pair_weight(form, r, re) result(f)
    integer(i8), intent(in) :: form
    real(dp), intent(in) :: r, re
    real(dp) :: f
    if (form == pair_weight_hl) then
      f = re / (r * r * r)
    else
      f = weight(r, re)
    end if
  end function pair_weight

  !> Number density n0 (Eq. 8) and lambda (Eq. 7) of a particle in the interior of a square
  !> (dim = 2) or cubic (dim = 3) lattice of spacing l0, for the radius re = re_over_l0 * l0.
  pure subroutine reference_lattice(dim, re_over_l0, l0, n0, lambda, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0, l0
    real(dp), intent(out) :: n0, lambda
    integer(i8), intent(out) :: info
    real(dp) :: sum_w, sum_wr2, sum_inv_r

    n0 = 0.0_dp
    lambda = 0.0_dp
    call lattice_sums(dim, re_over_l0, l0, sum_w, sum_wr2, sum_inv_r, info)
    if (info /= info_ok) return
    n0 = sum_w
    lambda = sum_wr2 / sum_w
  end subroutine reference_lattice

  !> Sum of 1/r over the neighbours 0 < r < re of an interior particle of the square/cubic
  !> lattice. It is the lattice sum that Eq. 25 (Dn/Dt) and Eq. 18 (grad w) produce for linear and
  !> quadratic velocities, and it normalises the lattice-consistent variants of those operators
  !> (mps_operators: number_density_rate_normalised, viscous_sbv_normalised).
  pure subroutine lattice_inverse_distance_sum(dim, re_over_l0, l0, sum_inv_r, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0, l0
    real(dp), intent(out) :: sum_inv_r
    integer(i8), intent(out) :: info
    real(dp) :: sum_w, sum_wr2
    call lattice_sums(dim, re_over_l0, l0, sum_w, sum_wr2, sum_inv_r, info)
  end subroutine lattice_inverse_distance_sum

  !> Number N0 of neighbours 0 < r < re of an interior particle of the square/cubic lattice (12 in
  !> 2-D at re = 2.1 l0): the reference of the neighbour-count free-surface criterion
  !> (mps_boundary: ppe_role_counted).
  pure subroutine lattice_neighbour_count(dim, re_over_l0, count, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0
    integer(i8), intent(out) :: count
    integer(i8), intent(out) :: info
    real(dp) :: sum_w, sum_wr2, sum_inv_r
    call lattice_sums(dim, re_over_l0, 1.0_dp, sum_w, sum_wr2, sum_inv_r, info, count)
  end subroutine lattice_neighbour_count

  !> The points k (in units of l0) of the square (dim = 2) or cubic (dim = 3) lattice with
  !> 0 < |k| < re_over_l0, the support of an interior particle of the reference lattice, in one
  !> fixed order (the last, vertical coordinate outermost), so that every lattice constant is a
  !> sum over the same points in the same order. info_bad_dim / info_bad_radius otherwise.
  pure subroutine lattice_points(dim, re_over_l0, points, count, info)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0
    real(dp), allocatable, intent(out) :: points(:, :)
    integer(i8), intent(out) :: count, info
    integer(i8) :: kmax, a, b, c, clo, chi
    real(dp) :: k(3)

    count = 0_i8
    if (dim /= 2_i8 .and. dim /= 3_i8) then
      info = info_bad_dim
      allocate(points(2, 0))
      return
    end if
    if (.not. re_over_l0 > 0.0_dp) then
      info = info_bad_radius
      allocate(points(dim, 0))
      return
    end if
    info = info_ok
    kmax = ceiling(re_over_l0, i8)
    allocate(points(dim, (2_i8 * kmax + 1_i8)**dim))
    clo = 0_i8
    chi = 0_i8
    if (dim == 3_i8) then
      clo = -kmax
      chi = kmax
    end if
    do c = clo, chi
      do b = -kmax, kmax
        do a = -kmax, kmax
          if (a == 0_i8 .and. b == 0_i8 .and. c == 0_i8) cycle
          k = real([a, b, c], dp)
          if (sqrt(sum(k * k)) >= re_over_l0) cycle
          count = count + 1_i8
          points(:, count) = k(:dim)
        end do
      end do
    end do
  end subroutine lattice_points

  !> Sums over the lattice points 0 < r < re around the origin: sum w (Eq. 8), sum w r^2 (the
  !> numerator of Eq. 7) and sum 1/r.
  pure subroutine lattice_sums(dim, re_over_l0, l0, sum_w, sum_wr2, sum_inv_r, info, count)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: re_over_l0, l0
    real(dp), intent(out) :: sum_w, sum_wr2, sum_inv_r
    integer(i8), intent(out) :: info
    !> the number of those points
    integer(i8), intent(out), optional :: count
    real(dp), allocatable :: points(:, :)
    integer(i8) :: m, k
    real(dp) :: re, r, w

    sum_w = 0.0_dp
    sum_wr2 = 0.0_dp
    sum_inv_r = 0.0_dp
    if (present(count)) count = 0_i8
    call lattice_points(dim, re_over_l0, points, m, info)
    if (info /= info_ok) return
    if (.not. l0 > 0.0_dp) then
      info = info_bad_radius
      return
    end if
    re = re_over_l0 * l0
    do k = 1_i8, m
      r = l0 * sqrt(sum(points(:, k) * points(:, k)))
      w = weight(r, re)
      sum_w = sum_w + w
      sum_wr2 = sum_wr2 + w * r * r
      sum_inv_r = sum_inv_r + 1.0_dp / r
    end do
    if (present(count)) count = m
  end subroutine lattice_sums

end module mps_weight
