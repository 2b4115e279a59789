!> The pressure Poisson equation (PPE): source terms and the Laplacian matrix (Eq. 6, or the HL
!> pair weights of mps_laplacian_hl).
!> Particle roles: role_unknown (0) rows of the system; role_dirichlet (1) pressure given
!> (free surface), eliminated into the right-hand side; role_excluded (2) not in the PPE
!> (dummy wall particles, which only complete the number density).
module mps_ppe
  use mps_kinds, only: dp, i8, max_dim, info_ok, info_coincident, info_bad_role, info_bad_csr, info_unsorted_rows
  use mps_operators, only: number_density_rate, pair_vector
  use mps_neighbours, only: running_sum
  use mps_weight, only: pair_weight, pair_weight_kernel
  implicit none
  private

  integer(i8), parameter, public :: role_unknown = 0_i8, role_dirichlet = 1_i8, role_excluded = 2_i8

  public :: source_density, compression_source_density, source_hs, assemble_laplacian_matrix, &
            assemble_weighted_laplacian_matrix

contains

  !> Standard MPS source term rho / dt^2 (n0 - n*_i) / n0 (Eq. 10).
  elemental function source_density(nd, n0, rho, dt) result(rhs)
    real(dp), intent(in) :: nd, n0, rho, dt
    real(dp) :: rhs
    rhs = rho / (dt * dt) * (n0 - nd) / n0
  end function source_density

  !> The compression side of Eq. 10: rho / dt^2 min(n0 - n*_i, 0) / n0 (derived here). A particle
  !> whose number density is below n0 gets no density-error source: beside a wall after an impact
  !> the run-up leaves a column whose particles are spread apart, and Eq. 10 gives it a suction
  !> that the clipping of negative pressure removes only where the solve leaves p < 0, while the
  !> suction has already lowered the pressure of the particles around it.
  elemental function compression_source_density(nd, n0, rho, dt) result(rhs)
    real(dp), intent(in) :: nd, n0, rho, dt
    real(dp) :: rhs
    rhs = rho / (dt * dt) * min(n0 - nd, 0.0_dp) / n0
  end function compression_source_density

  !> Higher-order source term as printed (Eq. 26; Eqs. 24-25 for Dn/Dt):
  !> -rho / (n0 dt) sum_j re / r_ij^3 (r_j - r_i) . (u*_j - u*_i) = rho / (n0 dt) (Dn/Dt)_i.
  subroutine source_hs(dim, n, pos, u, nnz, offsets, indices, re, n0, rho, dt, rhs, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re, n0, rho, dt
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: rhs(n)
    integer(i8), intent(out) :: info
    call number_density_rate(dim, n, pos, u, nnz, offsets, indices, re, rhs, info)
    rhs = rho / (n0 * dt) * rhs
  end subroutine source_hs

  !> Row numbers of the unknowns: row_of(i) = 0-based row of particle i, or -1.
  pure subroutine unknown_rows(n, role, row_of, nunknown, info)
    integer(i8), intent(in) :: n, role(n)
    integer(i8), intent(out) :: row_of(n), nunknown, info
    integer(i8) :: i
    info = info_ok
    nunknown = 0_i8
    do i = 1_i8, n
      row_of(i) = -1_i8
      if (role(i) == role_unknown) then
        row_of(i) = nunknown
        nunknown = nunknown + 1_i8
      else if (role(i) /= role_dirichlet .and. role(i) /= role_excluded) then
        info = info_bad_role
      end if
    end do
  end subroutine unknown_rows

  !> Entries of the Eq. 6 Laplacian matrix, 2 Ds / (n0 lambda) [w_ij (j /= i), -sum_j w_ij (j = i)],
  !> over the unknowns, and the Dirichlet part that moves to the right-hand side:
  !> dirichlet_term(row) = 2 Ds / (n0 lambda) sum_{j Dirichlet} w_ij p_j, so that
  !> A p_unknown = rhs - dirichlet_term (assemble_weighted_laplacian_matrix with the kernel weight).
  subroutine assemble_laplacian_matrix(dim, n, pos, role, p, nnz, offsets, indices, re, n0, lambda, &
                                       nunknown, capacity, row_ptr, cols, vals, dirichlet_term, info)
    integer(i8), intent(in) :: dim, n, nnz, nunknown, capacity
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0, lambda
    integer(i8), intent(in) :: role(n), offsets(0:n), indices(nnz)
    integer(i8), intent(out) :: row_ptr(0:nunknown), cols(capacity)
    real(dp), intent(out) :: vals(capacity), dirichlet_term(nunknown)
    integer(i8), intent(out) :: info
    call assemble_weighted_laplacian_matrix(dim, n, pos, role, p, nnz, offsets, indices, re, pair_weight_kernel, &
                                            2.0_dp * real(dim, dp) / (n0 * lambda), nunknown, capacity, row_ptr, &
                                            cols, vals, dirichlet_term, info)
  end subroutine assemble_laplacian_matrix

  !> A Laplacian matrix with the pair weight f_ij = pair_weight(weight_form, r_ij, re) (mps_weight;
  !> pair_weight_kernel, w_ij of Eq. 9, for Eq. 6; pair_weight_hl, re/r_ij^3, for HL), C [f_ij (j /= i), -sum_j f_ij (j = i)] over the unknowns, the diagonal summed over
  !> every neighbour that is not excluded, and the Dirichlet part that moves to the right-hand side,
  !> dirichlet_term(row) = C sum_{j Dirichlet} f_ij p_j, so that A p_unknown = rhs - dirichlet_term.
  !> A row holds its diagonal and one entry per unknown neighbour with 0 < r_ij < re, where either
  !> weight is positive. Columns come out in the order of the neighbour rows; a row whose columns
  !> are not strictly ascending (an unsorted or repeated neighbour row) returns info_unsorted_rows,
  !> so that the caller may declare the CSR matrix sorted. A neighbour that is not excluded and sits
  !> at the position of i (r_ij = 0, where f is infinite) returns info_coincident.
  !>
  !> One pass over the pairs, with no count pass before it: the row of the particle i with row
  !> number r (0-based) is first written from slot offsets(i-1) + r + 1 on, room for its diagonal and
  !> every neighbour (so that rows never overlap, capacity = nnz + nunknown), and the rows are then
  !> moved down to their CSR offsets row_ptr. The matrix is cols(1:row_ptr(nunknown)),
  !> vals(1:row_ptr(nunknown)); the slots beyond are left 0.
  subroutine assemble_weighted_laplacian_matrix(dim, n, pos, role, p, nnz, offsets, indices, re, weight_form, &
                                                coefficient, nunknown, capacity, row_ptr, cols, vals, &
                                                dirichlet_term, info)
    integer(i8), intent(in) :: dim, n, nnz, nunknown, capacity, weight_form
    real(dp), intent(in) :: pos(dim, n), p(n), re, coefficient
    integer(i8), intent(in) :: role(n), offsets(0:n), indices(nnz)
    integer(i8), intent(out) :: row_ptr(0:nunknown), cols(capacity)
    real(dp), intent(out) :: vals(capacity), dirichlet_term(nunknown)
    integer(i8), intent(out) :: info
    integer(i8), allocatable :: row_of(:), row_start(:)
    integer(i8) :: i, k, j, counted, row, start, slot, diag_slot, length, form
    real(dp) :: rij(max_dim), r, w, scale, diag, bc
    integer(i8) :: row_info

    ! the slots are all written below (the matrix, then the zeros beyond it), but for an error
    row_ptr = 0_i8
    dirichlet_term = 0.0_dp
    allocate(row_of(n), row_start(nunknown))
    call unknown_rows(n, role, row_of, counted, info)
    if (info == info_ok .and. counted /= nunknown) info = info_bad_role
    if (info == info_ok .and. (offsets(0) /= 0_i8 .or. offsets(n) /= nnz .or. capacity /= nnz + nunknown)) &
      info = info_bad_csr
    if (info == info_ok .and. any(offsets(1:n) < offsets(0:n - 1_i8))) info = info_bad_csr
    if (info /= info_ok) then
      cols = 0_i8
      vals = 0.0_dp
      return
    end if
    ! local copies: the parallel region would otherwise reread the dummy arguments at every pair
    scale = coefficient
    form = weight_form
    row_info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, w, row, start, slot, diag_slot, diag, bc) &
    !$omp reduction(max:row_info)
    do i = 1_i8, n
      row = row_of(i)
      if (row < 0_i8) cycle
      start = offsets(i - 1_i8) + row
      slot = start
      diag_slot = -1_i8
      diag = 0.0_dp
      bc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        if (role(j) == role_excluded) cycle
        call pair_vector(dim, n, pos, i, j, rij, r)
        if (r >= re) cycle
        if (r == 0.0_dp) then
          row_info = max(row_info, info_coincident)
          cycle
        end if
        w = pair_weight(form, r, re)
        diag = diag + w
        if (role(j) == role_dirichlet) then
          bc = bc + w * p(j)
          cycle
        end if
        if (diag_slot < 0_i8 .and. j > i) then
          slot = slot + 1_i8
          diag_slot = slot
        end if
        slot = slot + 1_i8
        cols(slot) = row_of(j)
        vals(slot) = scale * w
      end do
      if (diag_slot < 0_i8) then
        slot = slot + 1_i8
        diag_slot = slot
      end if
      cols(diag_slot) = row
      vals(diag_slot) = -scale * diag
      dirichlet_term(row + 1_i8) = scale * bc
      row_start(row + 1_i8) = start
      row_ptr(row + 1_i8) = slot - start
      do slot = start + 2_i8, start + row_ptr(row + 1_i8)
        if (cols(slot) <= cols(slot - 1_i8)) row_info = max(row_info, info_unsorted_rows)
      end do
    end do
    !$omp end parallel do
    info = row_info
    if (info /= info_ok) then
      row_ptr = 0_i8
      cols = 0_i8
      vals = 0.0_dp
      return
    end if
    call running_sum(row_ptr)
    ! every row moves down (row_ptr(row) <= row_start(row + 1)) and the rows in order, so that a
    ! forward copy never overwrites a slot still to be read
    do row = 0_i8, nunknown - 1_i8
      start = row_start(row + 1_i8)
      if (start == row_ptr(row)) cycle
      length = row_ptr(row + 1_i8) - row_ptr(row)
      do k = 1_i8, length
        cols(row_ptr(row) + k) = cols(start + k)
        vals(row_ptr(row) + k) = vals(start + k)
      end do
    end do
    cols(row_ptr(nunknown) + 1_i8:) = 0_i8
    vals(row_ptr(nunknown) + 1_i8:) = 0.0_dp
  end subroutine assemble_weighted_laplacian_matrix

end module mps_ppe
