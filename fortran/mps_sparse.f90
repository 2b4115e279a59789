!> Sparse linear algebra for the PPE solve: the CSR product and the l1-Jacobi smoother
!> that the CG and the fine level of its multigrid preconditioner use, threaded over rows.
!> Each row is summed by one thread in the stored order of its entries (gather only, no shared
!> accumulator), so the results are the same bit for bit at any thread count, and equal to
!> scipy's CSR product, which sums a row in the same order.
!> Matrices are CSR with 0-based row offsets and column indices, as scipy stores them.
module mps_sparse
  use mps_kinds, only: dp, i8, info_ok, info_bad_csr, info_bad_size
  implicit none
  private

  public :: csr_matvec, csr_l1_inverse, l1_jacobi

contains

  !> The checks a product can afford on every call: the sizes and the end points of the row
  !> offsets (mpsval.kernels.compiled.CsrMatrix checks the order of the offsets and the range of
  !> the columns once, when it takes the matrix).
  pure subroutine check_csr(nrow, ncol, nnz, row_ptr, info)
    integer(i8), intent(in) :: nrow, ncol, nnz, row_ptr(0:nrow)
    integer(i8), intent(out) :: info
    info = info_ok
    if (nrow < 0_i8 .or. ncol < 0_i8 .or. nnz < 0_i8) then
      info = info_bad_size
    else if (row_ptr(0) /= 0_i8 .or. row_ptr(nrow) /= nnz) then
      info = info_bad_csr
    end if
  end subroutine check_csr

  !> y = A x for the CSR matrix A (the products of the preconditioned CG on the PPE, Eq. 10 / 26
  !> with the Eq. 6 Laplacian; Gotoh & Khayyer 2008).
  subroutine csr_matvec(nrow, ncol, nnz, row_ptr, col, val, x, y, info)
    integer(i8), intent(in) :: nrow, ncol, nnz, row_ptr(0:nrow), col(nnz)
    real(dp), intent(in) :: val(nnz), x(ncol)
    real(dp), intent(out) :: y(nrow)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k
    real(dp) :: acc
    call check_csr(nrow, ncol, nnz, row_ptr, info)
    if (info /= info_ok) then
      y = 0.0_dp
      return
    end if
    !$omp parallel do schedule(static) private(k, acc)
    do i = 1_i8, nrow
      acc = 0.0_dp
      do k = row_ptr(i - 1_i8) + 1_i8, row_ptr(i)
        acc = acc + val(k) * x(col(k) + 1_i8)
      end do
      y(i) = acc
    end do
    !$omp end parallel do
  end subroutine csr_matvec

  !> 1 / (sum_j |a_ij|) per row: the l1 diagonal of the l1-Jacobi smoother (Baker, Falgout, Kolev
  !> & Yang 2011, SIAM J. Sci. Comput. 33, 2864), which converges for any symmetric positive
  !> definite A without an eigenvalue estimate; a row of zeros gets 0 (it is left unchanged).
  subroutine csr_l1_inverse(nrow, nnz, row_ptr, val, inverse, info)
    integer(i8), intent(in) :: nrow, nnz, row_ptr(0:nrow)
    real(dp), intent(in) :: val(nnz)
    real(dp), intent(out) :: inverse(nrow)
    integer(i8), intent(out) :: info
    integer(i8) :: i
    real(dp) :: total
    inverse = 0.0_dp
    call check_csr(nrow, nrow, nnz, row_ptr, info)
    if (info /= info_ok) return
    !$omp parallel do schedule(static) private(total)
    do i = 1_i8, nrow
      total = sum(abs(val(row_ptr(i - 1_i8) + 1_i8:row_ptr(i))))
      if (total > 0.0_dp) inverse(i) = 1.0_dp / total
    end do
    !$omp end parallel do
  end subroutine csr_l1_inverse

  !> sweeps l1-Jacobi iterations x <- x + D_l1^-1 (b - A x) on the PPE system (Baker et al. 2011),
  !> each from the previous iterate as a whole (Jacobi, not Gauss-Seidel: no ordering, so it
  !> threads without colouring and is symmetric, as a CG preconditioner's smoother must be).
  subroutine l1_jacobi(nrow, nnz, row_ptr, col, val, inverse, b, sweeps, x, info)
    integer(i8), intent(in) :: nrow, nnz, row_ptr(0:nrow), col(nnz), sweeps
    real(dp), intent(in) :: val(nnz), inverse(nrow), b(nrow)
    real(dp), intent(inout) :: x(nrow)
    integer(i8), intent(out) :: info
    real(dp), allocatable :: previous(:)
    integer(i8) :: sweep, i, k
    real(dp) :: acc
    call check_csr(nrow, nrow, nnz, row_ptr, info)
    if (info /= info_ok) return
    if (sweeps < 0_i8) then
      info = info_bad_size
      return
    end if
    allocate(previous(nrow))
    do sweep = 1_i8, sweeps
      previous = x
      !$omp parallel do schedule(static) private(k, acc)
      do i = 1_i8, nrow
        acc = b(i)
        do k = row_ptr(i - 1_i8) + 1_i8, row_ptr(i)
          acc = acc - val(k) * previous(col(k) + 1_i8)
        end do
        x(i) = previous(i) + inverse(i) * acc
      end do
      !$omp end parallel do
    end do
  end subroutine l1_jacobi

end module mps_sparse
