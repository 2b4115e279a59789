!> Neighbour search: a cell-linked list turned into CSR rows (count pass, then fill pass).
!> Row i holds every j /= i with |r_j - r_i|^2 <= radius^2, in ascending j, as 0-based indices.
module mps_neighbours
  use mps_kinds, only: dp, i8, info_ok, info_bad_dim, info_bad_radius, info_nonfinite, &
                       info_grid_too_large, info_bad_csr, info_bad_size
  use, intrinsic :: ieee_arithmetic, only: ieee_is_finite
  implicit none
  private

  public :: count_neighbours, fill_neighbours, find_neighbours_in_room, count_sublist, fill_sublist, running_sum

  !> cells are a little larger than the radius so that rounding in the cell index can never
  !> push a particle at exactly the radius two cells away
  real(dp), parameter :: cell_margin = 1.0e-6_dp

contains

  !> Cell-linked list: particles of cell c (0-based, x fastest) are
  !> cell_particles(cell_start(c)+1 : cell_start(c+1)), in ascending particle index.
  subroutine build_cells(dim, n, pos, radius, ncell, origin, h, cell_of, cell_start, cell_particles, info)
    integer(i8), intent(in) :: dim, n
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(out) :: ncell(3)
    real(dp), intent(out) :: origin(3), h
    integer(i8), allocatable, intent(out) :: cell_of(:), cell_start(:), cell_particles(:)
    integer(i8), intent(out) :: info
    integer(i8) :: i, a, c, total, grid_limit
    integer(i8) :: cc(3)
    integer(i8), allocatable :: fill(:)
    real(dp) :: extent

    info = info_ok
    ncell = 1_i8
    origin = 0.0_dp
    h = radius * (1.0_dp + cell_margin)
    if (dim /= 2_i8 .and. dim /= 3_i8) then
      info = info_bad_dim
      return
    end if
    if (.not. (radius > 0.0_dp .and. ieee_is_finite(radius))) then
      info = info_bad_radius
      return
    end if
    if (.not. all(ieee_is_finite(pos))) then
      info = info_nonfinite
      return
    end if
    ! at most 64 cells per particle plus 2^22 (32 MiB of cell offsets)
    grid_limit = 64_i8 * n + 4194304_i8
    total = 1_i8
    do a = 1_i8, dim
      if (n > 0_i8) then
        origin(a) = minval(pos(a, :))
        extent = maxval(pos(a, :)) - origin(a)
      else
        extent = 0.0_dp
      end if
      if (extent / h > real(grid_limit, dp)) then
        info = info_grid_too_large
        return
      end if
      ncell(a) = int(extent / h, i8) + 1_i8
      total = total * ncell(a)
      if (total > grid_limit) then
        info = info_grid_too_large
        return
      end if
    end do

    allocate(cell_of(n), cell_start(0:total), cell_particles(n), fill(0:total - 1_i8))
    cell_start = 0_i8
    do i = 1_i8, n
      cc = 0_i8
      do a = 1_i8, dim
        cc(a) = min(int((pos(a, i) - origin(a)) / h, i8), ncell(a) - 1_i8)
      end do
      c = cc(1) + ncell(1) * (cc(2) + ncell(2) * cc(3))
      cell_of(i) = c
      cell_start(c + 1_i8) = cell_start(c + 1_i8) + 1_i8
    end do
    do c = 1_i8, total
      cell_start(c) = cell_start(c) + cell_start(c - 1_i8)
    end do
    fill = cell_start(0:total - 1_i8)
    do i = 1_i8, n
      c = cell_of(i)
      fill(c) = fill(c) + 1_i8
      cell_particles(fill(c)) = i
    end do
  end subroutine build_cells

  !> Visits the candidate neighbours of particle i (all particles of the 3^dim cells around it)
  !> and keeps those within the radius: collects at most size(found) of them, counts all.
  !> The kept ones of each cell form an ascending run, found(run_end(k-1)+1 : run_end(k)).
  pure subroutine gather_row(dim, n, pos, radius2, ncell, cell_of, cell_start, cell_particles, i, &
                             found, nfound, run_end, nrun)
    integer(i8), intent(in) :: dim, n, i
    real(dp), intent(in) :: pos(dim, n), radius2
    integer(i8), intent(in) :: ncell(3), cell_of(n), cell_start(0:), cell_particles(n)
    integer(i8), intent(inout) :: found(:)
    integer(i8), intent(out) :: nfound, run_end(27), nrun
    integer(i8) :: cc(3), lo(3), hi(3), cx, cy, cz, c, k, j

    c = cell_of(i)
    cc(1) = mod(c, ncell(1))
    cc(2) = mod(c / ncell(1), ncell(2))
    cc(3) = c / (ncell(1) * ncell(2))
    lo = max(cc - 1_i8, 0_i8)
    hi = min(cc + 1_i8, ncell - 1_i8)
    nfound = 0_i8
    nrun = 0_i8
    do cz = lo(3), hi(3)
      do cy = lo(2), hi(2)
        do cx = lo(1), hi(1)
          c = cx + ncell(1) * (cy + ncell(2) * cz)
          do k = cell_start(c) + 1_i8, cell_start(c + 1_i8)
            j = cell_particles(k)
            if (j == i) cycle
            if (squared_distance(dim, n, pos, i, j) <= radius2) then
              nfound = nfound + 1_i8
              if (nfound <= size(found, kind=i8)) found(nfound) = j - 1_i8
            end if
          end do
          nrun = nrun + 1_i8
          run_end(nrun) = nfound
        end do
      end do
    end do
  end subroutine gather_row

  !> |r_j - r_i|^2, summed in component order; dim is 2 or 3 (build_cells checks it). Written out
  !> per dimension rather than as a loop over the components, whose trip count the candidate loop
  !> would otherwise test at every candidate.
  pure real(dp) function squared_distance(dim, n, pos, i, j) result(d2)
    integer(i8), intent(in) :: dim, n, i, j
    real(dp), intent(in) :: pos(dim, n)
    real(dp) :: dx, dy, dz
    dx = pos(1, j) - pos(1, i)
    dy = pos(2, j) - pos(2, i)
    d2 = dx * dx + dy * dy
    if (dim == 3_i8) then
      dz = pos(3, j) - pos(3, i)
      d2 = d2 + dz * dz
    end if
  end function squared_distance

  !> Neighbour counts as CSR offsets: offsets(i) - offsets(i-1) = number of j /= i with
  !> |r_j - r_i| <= radius (the support of the kernel of Eq. 9, boundary included).
  subroutine count_neighbours(dim, n, pos, radius, offsets, info)
    integer(i8), intent(in) :: dim, n
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(out) :: offsets(0:n)
    integer(i8), intent(out) :: info
    integer(i8) :: ncell(3), i, nfound
    integer(i8), allocatable :: cell_of(:), cell_start(:), cell_particles(:)
    integer(i8) :: no_storage(0), run_end(27), nrun
    real(dp) :: origin(3), h, radius2

    offsets = 0_i8
    call build_cells(dim, n, pos, radius, ncell, origin, h, cell_of, cell_start, cell_particles, info)
    if (info /= info_ok) return
    radius2 = radius * radius
    !$omp parallel do schedule(static) private(nfound, no_storage, run_end, nrun)
    do i = 1_i8, n
      call gather_row(dim, n, pos, radius2, ncell, cell_of, cell_start, cell_particles, i, &
                      no_storage, nfound, run_end, nrun)
      offsets(i) = nfound
    end do
    !$omp end parallel do
    call running_sum(offsets)
  end subroutine count_neighbours

  !> Neighbour indices for the offsets of count_neighbours, each row in ascending order.
  subroutine fill_neighbours(dim, n, pos, radius, nnz, offsets, indices, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(in) :: offsets(0:n)
    integer(i8), intent(out) :: indices(nnz)
    integer(i8), intent(out) :: info
    integer(i8) :: ncell(3), i, nfound, first, last, run_end(27), nrun
    integer(i8), allocatable :: cell_of(:), cell_start(:), cell_particles(:), buffer(:)
    real(dp) :: origin(3), h, radius2
    integer(i8) :: row_info, longest

    indices = 0_i8
    call build_cells(dim, n, pos, radius, ncell, origin, h, cell_of, cell_start, cell_particles, info)
    if (info /= info_ok) return
    if (offsets(0) /= 0_i8 .or. offsets(n) /= nnz) then
      info = info_bad_csr
      return
    end if
    radius2 = radius * radius
    row_info = info_ok
    longest = 0_i8
    do i = 1_i8, n
      longest = max(longest, offsets(i) - offsets(i - 1_i8))
    end do
    !$omp parallel private(nfound, first, last, run_end, nrun, buffer) reduction(max:row_info)
    allocate(buffer(longest))
    !$omp do schedule(static)
    do i = 1_i8, n
      first = offsets(i - 1_i8) + 1_i8
      last = offsets(i)
      if (last < first - 1_i8) then
        row_info = info_bad_csr
        cycle
      end if
      call gather_row(dim, n, pos, radius2, ncell, cell_of, cell_start, cell_particles, i, &
                      indices(first:last), nfound, run_end, nrun)
      if (nfound /= last - first + 1_i8) then
        row_info = info_bad_csr
        cycle
      end if
      call merge_runs(indices(first:last), run_end, nrun, buffer)
    end do
    !$omp end do
    !$omp end parallel
    info = row_info
  end subroutine fill_neighbours

  !> The neighbour search in one pass over the candidates, into room given per row (a Verlet list
  !> gives the rows of its last build, less the slack the caller adds): row i is gathered from slot
  !> sum_{k<i} room(k) + 1 on, its count stored, and the rows are then closed up to their CSR
  !> offsets (each moves down, in order, so that a forward copy never overwrites a slot still to be
  !> read). offsets are those of count_neighbours and indices(1:offsets(n)) those of
  !> fill_neighbours. A row longer than its room returns info_bad_size with the offsets complete
  !> (fill_neighbours then gives the indices) and indices left 0.
  subroutine find_neighbours_in_room(dim, n, pos, radius, room, capacity, offsets, indices, info)
    integer(i8), intent(in) :: dim, n, capacity
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(in) :: room(n)
    integer(i8), intent(out) :: offsets(0:n), indices(capacity)
    integer(i8), intent(out) :: info
    integer(i8) :: ncell(3), i, k, nfound, run_end(27), nrun, start, length, most, row_info
    integer(i8), allocatable :: cell_of(:), cell_start(:), cell_particles(:), room_start(:), buffer(:)
    real(dp) :: origin(3), h, radius2

    offsets = 0_i8
    call build_cells(dim, n, pos, radius, ncell, origin, h, cell_of, cell_start, cell_particles, info)
    if (info == info_ok .and. (any(room < 0_i8) .or. sum(room) /= capacity)) info = info_bad_size
    if (info /= info_ok) then
      indices = 0_i8
      return
    end if
    allocate(room_start(0:n))
    room_start(0) = 0_i8
    room_start(1:) = room
    call running_sum(room_start)
    most = 0_i8
    if (n > 0_i8) most = maxval(room)
    radius2 = radius * radius
    row_info = info_ok
    !$omp parallel private(nfound, run_end, nrun, buffer) reduction(max:row_info)
    allocate(buffer(most))
    !$omp do schedule(static)
    do i = 1_i8, n
      call gather_row(dim, n, pos, radius2, ncell, cell_of, cell_start, cell_particles, i, &
                      indices(room_start(i - 1_i8) + 1_i8:room_start(i)), nfound, run_end, nrun)
      offsets(i) = nfound
      if (nfound > room(i)) then
        row_info = info_bad_size
        cycle
      end if
      call merge_runs(indices(room_start(i - 1_i8) + 1_i8:room_start(i - 1_i8) + nfound), run_end, nrun, buffer)
    end do
    !$omp end do
    !$omp end parallel
    call running_sum(offsets)
    info = row_info
    if (info /= info_ok) then
      indices = 0_i8
      return
    end if
    do i = 1_i8, n
      start = room_start(i - 1_i8)
      length = offsets(i) - offsets(i - 1_i8)
      if (start == offsets(i - 1_i8)) cycle
      do k = 1_i8, length
        indices(offsets(i - 1_i8) + k) = indices(start + k)
      end do
    end do
    indices(offsets(n) + 1_i8:) = 0_i8
  end subroutine find_neighbours_in_room

  !> Sub-list of a CSR neighbour list (a Verlet list of a smaller radius, the shorter kernel
  !> radius of Eqs. 4, 8 and 14): row counts of the pairs i, j < m with |r_j - r_i| <= radius.
  subroutine count_sublist(dim, n, pos, nnz, offsets, indices, radius, m, sub_offsets, info)
    integer(i8), intent(in) :: dim, n, nnz, m
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    integer(i8), intent(out) :: sub_offsets(0:m)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, kept
    real(dp) :: radius2

    sub_offsets = 0_i8
    info = sublist_arguments(n, radius, m)
    if (info /= info_ok) return
    radius2 = radius * radius
    !$omp parallel do schedule(static) private(k, j, kept)
    do i = 1_i8, m
      kept = 0_i8
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        if (j <= m) then
          if (squared_distance(dim, n, pos, i, j) <= radius2) kept = kept + 1_i8
        end if
      end do
      sub_offsets(i) = kept
    end do
    !$omp end parallel do
    call running_sum(sub_offsets)
  end subroutine count_sublist

  !> Fill pass of count_sublist: the kept indices, in the order of the parent rows (ascending).
  subroutine fill_sublist(dim, n, pos, nnz, offsets, indices, radius, m, sub_nnz, sub_offsets, &
                          sub_indices, info)
    integer(i8), intent(in) :: dim, n, nnz, m, sub_nnz
    real(dp), intent(in) :: pos(dim, n), radius
    integer(i8), intent(in) :: offsets(0:n), indices(nnz), sub_offsets(0:m)
    integer(i8), intent(out) :: sub_indices(sub_nnz)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, slot, row_info
    real(dp) :: radius2

    sub_indices = 0_i8
    info = sublist_arguments(n, radius, m)
    if (info /= info_ok) return
    if (sub_offsets(0) /= 0_i8 .or. sub_offsets(m) /= sub_nnz) then
      info = info_bad_csr
      return
    end if
    radius2 = radius * radius
    row_info = info_ok
    !$omp parallel do schedule(static) private(k, j, slot) reduction(max:row_info)
    do i = 1_i8, m
      slot = sub_offsets(i - 1_i8)
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        if (j > m) cycle
        if (squared_distance(dim, n, pos, i, j) > radius2) cycle
        slot = slot + 1_i8
        if (slot > sub_offsets(i)) then
          row_info = info_bad_csr
          exit
        end if
        sub_indices(slot) = j - 1_i8
      end do
      if (slot /= sub_offsets(i)) row_info = info_bad_csr
    end do
    !$omp end parallel do
    info = row_info
  end subroutine fill_sublist

  pure integer(i8) function sublist_arguments(n, radius, m) result(info)
    integer(i8), intent(in) :: n, m
    real(dp), intent(in) :: radius
    info = info_ok
    if (.not. (radius > 0.0_dp .and. ieee_is_finite(radius))) info = info_bad_radius
    if (m < 0_i8 .or. m > n) info = info_bad_csr
  end function sublist_arguments

  !> Row counts (in offsets(1:)) turned into CSR offsets, in place: offsets(k) += offsets(k-1).
  pure subroutine running_sum(offsets)
    integer(i8), intent(inout) :: offsets(0:)
    integer(i8) :: k
    do k = 1_i8, ubound(offsets, 1, kind=i8)
      offsets(k) = offsets(k) + offsets(k - 1_i8)
    end do
  end subroutine running_sum

  !> Ascending sort of a row made of ascending runs a(run_end(k-1)+1 : run_end(k)), k = 1..nrun
  !> (one per cell): neighbouring runs are merged pairwise until one is left.
  pure subroutine merge_runs(a, run_end, nrun, buffer)
    integer(i8), intent(inout) :: a(:), run_end(:), buffer(:)
    integer(i8), intent(in) :: nrun
    integer(i8) :: runs, k, merged, lo

    runs = nrun
    do while (runs > 1_i8)
      merged = 0_i8
      ! run_end(merged) is written behind the entries k - 1, k, k + 1 still to be read
      do k = 1_i8, runs, 2_i8
        lo = 0_i8
        if (k > 1_i8) lo = run_end(k - 1_i8)
        merged = merged + 1_i8
        if (k == runs) then
          run_end(merged) = run_end(k)
          cycle
        end if
        call merge_two(a(lo + 1_i8:run_end(k + 1_i8)), run_end(k) - lo, buffer)
        run_end(merged) = run_end(k + 1_i8)
      end do
      runs = merged
    end do
  end subroutine merge_runs

  !> Merges the ascending halves a(1:left) and a(left+1:) in place (buffer holds the left half).
  pure subroutine merge_two(a, left, buffer)
    integer(i8), intent(inout) :: a(:), buffer(:)
    integer(i8), intent(in) :: left
    integer(i8) :: p, q, out, total

    total = size(a, kind=i8)
    if (left == 0_i8 .or. left == total) return
    if (a(left) <= a(left + 1_i8)) return
    buffer(1:left) = a(1:left)
    p = 1_i8
    q = left + 1_i8
    out = 1_i8
    do while (p <= left .and. q <= total)
      if (buffer(p) <= a(q)) then
        a(out) = buffer(p)
        p = p + 1_i8
      else
        a(out) = a(q)
        q = q + 1_i8
      end if
      out = out + 1_i8
    end do
    if (p <= left) a(out:total) = buffer(p:left)
  end subroutine merge_two

end module mps_neighbours
