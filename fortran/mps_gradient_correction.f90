!> Gradient correction (GC) of Khayyer & Gotoh (2011, J. Comput. Phys. 230, 3093-3118): the
!> factor Ds/n0 of an MPS pressure gradient (Eqs. 4-5 and 14 of Gotoh & Khayyer 2008, and the
!> variants of mps_operators) is replaced by the corrective matrix
!>   C_i = [sum_j w(r_ij) r_ij (x) r_ij / r_ij^2]^(-1),   r_ij = r_j - r_i,
!> summed over the same neighbours and radius as the gradient, so that
!>   <grad p>_i = C_i sum_j f_ij w(r_ij) r_ij / r_ij^2
!> with f_ij the pressure factor of the gradient's form. With f_ij = p_j - p_i this is exact for a
!> linear p on any distribution: sum_j w (g . r_ij) r_ij / r_ij^2 = M_i g. On the interior of the
!> square/cubic lattice M_i = (n0/Ds) I (cubic symmetry), so GC changes nothing there.
!>
!> M_i is symmetric positive semi-definite. Where it is ill-conditioned (a splash particle with
!> few neighbours, neighbours on a line) its inverse amplifies the error of the stencil along the
!> weak direction without bound, so M_i falls back to its lattice value (n0/Ds) I, i.e.
!> C_i = (Ds/n0) I and the uncorrected gradient, whenever its smallest eigenvalue is not above
!> min_ratio times its largest (derived here; the ratio is a method option). The eigenvalues come
!> from the cyclic Jacobi method (Golub & Van Loan, Matrix Computations, Sec. 8.5), which serves
!> any dim and gives the eigenvectors for the inverse as well.
module mps_gradient_correction
  use mps_kinds, only: dp, i8, max_dim, info_ok
  use mps_weight, only: weight
  use mps_operators, only: pair_in_support
  implicit none
  private

  public :: correction_matrices, corrected_gradient

  !> Jacobi sweeps allowed; a symmetric 2x2 matrix needs one rotation, a 3x3 typically 3-4 sweeps
  integer(i8), parameter :: max_sweeps = 30_i8

contains

  !> Eigenvalues and orthonormal eigenvectors (columns) of a symmetric dim x dim matrix by cyclic
  !> Jacobi rotations (Golub & Van Loan, Matrix Computations, 4th ed., Algs. 8.5.1-8.5.3): the
  !> rotation J in the (p, q) plane with tau = (a_qq - a_pp)/(2 a_pq), t = sign(tau)/(|tau| +
  !> sqrt(1 + tau^2)), c = 1/sqrt(1 + t^2), s = t c (J_pp = J_qq = c, J_pq = s, J_qp = -s) zeroes
  !> a_pq of J^T A J; sweeps stop once the off-diagonal part is below the rounding unit times the
  !> norm of the matrix. Only rows and columns p and q change, so they are updated alone.
  pure subroutine symmetric_eigen(dim, a, values, vectors)
    integer(i8), intent(in) :: dim
    real(dp), intent(in) :: a(dim, dim)
    real(dp), intent(out) :: values(dim), vectors(dim, dim)
    real(dp) :: s(dim, dim), saved(dim), tau, t, c, sn, off, total
    integer(i8) :: sweep, p, q, k

    s = a
    vectors = 0.0_dp
    do k = 1_i8, dim
      vectors(k, k) = 1.0_dp
    end do
    total = sum(s * s)
    do sweep = 1_i8, max_sweeps
      off = 0.0_dp
      do q = 2_i8, dim
        off = off + 2.0_dp * sum(s(1:q - 1_i8, q)**2)
      end do
      if (off <= (epsilon(1.0_dp)**2) * total) exit
      do p = 1_i8, dim - 1_i8
        do q = p + 1_i8, dim
          if (s(p, q) == 0.0_dp) cycle
          tau = (s(q, q) - s(p, p)) / (2.0_dp * s(p, q))
          t = sign(1.0_dp, tau) / (abs(tau) + sqrt(1.0_dp + tau * tau))
          c = 1.0_dp / sqrt(1.0_dp + t * t)
          sn = t * c
          saved = s(:, p)                       ! A J: columns p and q
          s(:, p) = c * saved - sn * s(:, q)
          s(:, q) = sn * saved + c * s(:, q)
          saved = s(p, :)                       ! J^T (A J): rows p and q
          s(p, :) = c * saved - sn * s(q, :)
          s(q, :) = sn * saved + c * s(q, :)
          saved = vectors(:, p)                 ! V J
          vectors(:, p) = c * saved - sn * vectors(:, q)
          vectors(:, q) = sn * saved + c * vectors(:, q)
        end do
      end do
    end do
    do k = 1_i8, dim
      values(k) = s(k, k)
    end do
  end subroutine symmetric_eigen

  !> Corrective matrices of the GC (Khayyer & Gotoh 2011): M_i = sum_j w(r_ij) r_ij (x) r_ij / r_ij^2
  !> over the neighbours 0 < r_ij < re, and c(:, :, i) = M_i^(-1) (= V diag(1/lambda) V^T from
  !> symmetric_eigen, symmetric to the last bit) where lambda_min > min_ratio lambda_max; elsewhere
  !> the lattice value, c(:, :, i) = (Ds/n0) I (derived here; see the module header). inverted(i) is
  !> 1 where M_i was inverted, 0 where it fell back. info is info_coincident for a pair at r = 0.
  subroutine correction_matrices(dim, n, pos, nnz, offsets, indices, re, n0, min_ratio, c, inverted, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re, n0, min_ratio
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: c(dim, dim, n)
    integer(i8), intent(out) :: inverted(n), info
    integer(i8) :: i, k, j, a, b
    real(dp) :: rij(max_dim), r, pair_weight, moment(dim, dim), values(dim), vectors(dim, dim)
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, a, b, rij, r, pair_weight, moment, values, vectors, inside) &
    !$omp reduction(max:info)
    do i = 1_i8, n
      moment = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        pair_weight = weight(r, re) / (r * r)
        do b = 1_i8, dim
          moment(:, b) = moment(:, b) + pair_weight * rij(:dim) * rij(b)
        end do
      end do
      call symmetric_eigen(dim, moment, values, vectors)
      ! a strict test, so that an isolated particle (M_i = 0, every eigenvalue 0) falls back too
      if (minval(values) > min_ratio * maxval(values)) then
        do b = 1_i8, dim
          do a = 1_i8, dim
            c(a, b, i) = sum(vectors(a, :) * vectors(b, :) / values)
          end do
        end do
        inverted(i) = 1_i8
      else
        c(:, :, i) = 0.0_dp
        do a = 1_i8, dim
          c(a, a, i) = real(dim, dp) / n0
        end do
        inverted(i) = 0_i8
      end if
    end do
    !$omp end parallel do
  end subroutine correction_matrices

  !> The GC of any MPS pressure gradient of mps_operators (derived here from Khayyer & Gotoh
  !> 2011): those gradients are grad_i = (Ds/n0) S_i with S_i = sum_j f_ij w(r_ij) r_ij / r_ij^2,
  !> so the corrected gradient C_i S_i is corrected(:, i) = (n0/Ds) c(:, :, i) grad(:, i), with
  !> c from correction_matrices over the gradient's own neighbours and radius.
  subroutine corrected_gradient(dim, n, c, n0, grad, corrected)
    integer(i8), intent(in) :: dim, n
    real(dp), intent(in) :: c(dim, dim, n), n0, grad(dim, n)
    real(dp), intent(out) :: corrected(dim, n)
    integer(i8) :: i

    !$omp parallel do schedule(static)
    do i = 1_i8, n
      corrected(:, i) = n0 / real(dim, dp) * matmul(c(:, :, i), grad(:, i))
    end do
    !$omp end parallel do
  end subroutine corrected_gradient

end module mps_gradient_correction
