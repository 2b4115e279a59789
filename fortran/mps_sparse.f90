!> Sparse linear algebra for the PPE solve: the CSR product and the l1-Jacobi and hybrid
!> l1-Gauss-Seidel smoothers that the CG and the fine level of its multigrid preconditioner use,
!> threaded over rows (over fixed row blocks for Gauss-Seidel).
!> Each row is summed by one thread in the stored order of its entries (gather only, no shared
!> accumulator), so the results are the same bit for bit at any thread count, and equal to
!> scipy's CSR product, which sums a row in the same order.
!> Matrices are CSR with 0-based row offsets and column indices, as scipy stores them.
module mps_sparse
  use mps_kinds, only: dp, i8, info_ok, info_bad_csr, info_bad_size
  implicit none
  private

  public :: csr_matvec, csr_l1_inverse, l1_jacobi, csr_block_l1_inverse, l1_gauss_seidel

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

  !> info of check_csr for a square matrix, then info_bad_size where an iteration or block
  !> count is below its least value (the smoothers' own argument).
  pure subroutine check_smoother_csr(nrow, nnz, row_ptr, count, least, info)
    integer(i8), intent(in) :: nrow, nnz, row_ptr(0:nrow), count, least
    integer(i8), intent(out) :: info
    call check_csr(nrow, nrow, nnz, row_ptr, info)
    if (info == info_ok .and. count < least) info = info_bad_size
  end subroutine check_smoother_csr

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
    call check_smoother_csr(nrow, nnz, row_ptr, sweeps, 0_i8, info)
    if (info /= info_ok) return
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

  !> 1 / (a_ii + sum_{j outside the block of i} |a_ij|) per row, the blocks being the rows
  !> 1..block_rows, block_rows+1..2 block_rows, ...: the diagonal of the hybrid l1-Gauss-Seidel
  !> smoother over those blocks (Baker, Falgout, Kolev & Yang 2011, Sec. 6: Gauss-Seidel within a
  !> block, Jacobi between blocks, each row's diagonal raised by the l1 norm of its entries in other
  !> blocks, which makes the smoother convergent for any symmetric positive definite A); a row whose
  !> sum is not positive gets 0 (it is left unchanged).
  subroutine csr_block_l1_inverse(nrow, nnz, block_rows, row_ptr, col, val, inverse, info)
    integer(i8), intent(in) :: nrow, nnz, block_rows, row_ptr(0:nrow), col(nnz)
    real(dp), intent(in) :: val(nnz)
    real(dp), intent(out) :: inverse(nrow)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, first, last
    real(dp) :: total
    inverse = 0.0_dp
    call check_smoother_csr(nrow, nnz, row_ptr, block_rows, 1_i8, info)
    if (info /= info_ok) return
    !$omp parallel do schedule(static) private(k, j, first, last, total)
    do i = 1_i8, nrow
      first = ((i - 1_i8) / block_rows) * block_rows + 1_i8
      last = min(first + block_rows - 1_i8, nrow)
      total = 0.0_dp
      do k = row_ptr(i - 1_i8) + 1_i8, row_ptr(i)
        j = col(k) + 1_i8
        if (j == i) then
          total = total + val(k)
        else if (j < first .or. j > last) then
          total = total + abs(val(k))
        end if
      end do
      if (total > 0.0_dp) inverse(i) = 1.0_dp / total
    end do
    !$omp end parallel do
  end subroutine csr_block_l1_inverse

  !> One sweep of hybrid l1-Gauss-Seidel (Baker et al. 2011, Sec. 6) over the row blocks of
  !> csr_block_l1_inverse, whose inverse it takes: within each block the rows in order (reverse =
  !> .true.: in reverse order) x_i <- x_i + inverse_i (b_i - sum_j a_ij x_j), with the block's newest
  !> values and the values of the other blocks from before the sweep. The blocks are fixed by
  !> block_rows, not by the threads that take them, so the result is the same bit for bit at any
  !> thread count; a forward sweep followed by a reverse one is symmetric, as the smoother of a CG
  !> preconditioner must be.
  subroutine l1_gauss_seidel(nrow, nnz, block_rows, row_ptr, col, val, inverse, b, reverse, x, info)
    integer(i8), intent(in) :: nrow, nnz, block_rows, row_ptr(0:nrow), col(nnz)
    real(dp), intent(in) :: val(nnz), inverse(nrow), b(nrow)
    logical, intent(in) :: reverse
    real(dp), intent(inout) :: x(nrow)
    integer(i8), intent(out) :: info
    real(dp), allocatable :: before(:)
    integer(i8) :: block, first, last, i, step, k, j
    real(dp) :: acc
    call check_smoother_csr(nrow, nnz, row_ptr, block_rows, 1_i8, info)
    if (info /= info_ok) return
    allocate(before(nrow))
    before = x
    step = merge(-1_i8, 1_i8, reverse)
    !$omp parallel do schedule(static) private(first, last, i, k, j, acc)
    do block = 0_i8, (nrow - 1_i8) / block_rows
      first = block * block_rows + 1_i8
      last = min(first + block_rows - 1_i8, nrow)
      do i = merge(last, first, reverse), merge(first, last, reverse), step
        acc = b(i)
        do k = row_ptr(i - 1_i8) + 1_i8, row_ptr(i)
          j = col(k) + 1_i8
          if (j < first .or. j > last) then
            acc = acc - val(k) * before(j)
          else
            acc = acc - val(k) * x(j)
          end if
        end do
        x(i) = x(i) + inverse(i) * acc
      end do
    end do
    !$omp end parallel do
  end subroutine l1_gauss_seidel

end module mps_sparse
