!> Kinds used by every mpsval kernel. This is the only place kinds are named.
!> The f2py boundary (mps_api) uses c_double / c_int64_t directly, because f2py maps
!> other named kinds to single precision.
module mps_kinds
  use, intrinsic :: iso_c_binding, only: c_double, c_int64_t
  implicit none
  private

  integer, parameter, public :: dp = c_double
  integer, parameter, public :: i8 = c_int64_t
  !> the largest dimension: pair vectors are fixed-size arrays of this length, zero beyond dim, so
  !> that gfortran keeps them out of stack-allocated dim-sized temporaries (measured with
  !> callgrind: the Eq. 6 Laplacian took 1.2 times the instructions with dim-sized arrays)
  integer(i8), parameter, public :: max_dim = 3_i8

  !> info codes returned by every kernel (0 = success); mps_api's api_constants exports them and
  !> tests/test_kernel_constants.py checks their mirrors in mpsval/kernels/constants.py
  integer(i8), parameter, public :: info_ok = 0_i8
  integer(i8), parameter, public :: info_bad_dim = 1_i8
  integer(i8), parameter, public :: info_bad_radius = 2_i8
  integer(i8), parameter, public :: info_nonfinite = 3_i8
  integer(i8), parameter, public :: info_coincident = 4_i8
  integer(i8), parameter, public :: info_bad_csr = 5_i8
  integer(i8), parameter, public :: info_grid_too_large = 6_i8
  integer(i8), parameter, public :: info_bad_size = 7_i8
  integer(i8), parameter, public :: info_bad_role = 8_i8
  integer(i8), parameter, public :: info_unsorted_rows = 9_i8
end module mps_kinds
