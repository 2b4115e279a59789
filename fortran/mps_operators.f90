!> The discrete MPS operators of Gotoh & Khayyer (2008). Every routine loops over destination
!> particles i and gathers from the neighbours j of the CSR list (0-based indices) that lie
!> inside its own radius re; a list built for a larger radius can be reused. Each result
!> depends only on the row of i, so it is the same for any thread count.
!>
!> The pair skeleton (r_ij, its length, the cut r >= re, the coincident check r = 0 that sets
!> info) is written once, in pair_in_support; every OpenMP pair loop calls it (gfortran inlines
!> it). There is one loop per operator family; the public routines only choose the family's
!> parameters and apply the constant factors:
!> - number density, sum_j w_ij (Eq. 8);
!> - Laplacians, sum_j (u_j - u_i) w_ij for m components (laplacian_pair_sum): Eq. 6 for a
!>   scalar and for a vector field;
!> - pressure gradients (pressure_pair_sum, after its p-hat pass minimum_neighbour_pressure):
!>   Eqs. 4-5, Eq. 14, its variant without p-hat and Eq. 4 with p-hat_i = p_i (the gradient
!>   correction of mps_gradient_correction applies to any of them);
!> - rates, sum_j -re (r_j - r_i) . (u_j - u_i) / r_ij^3 (rate_pair_sum): Dn/Dt (Eq. 25), its
!>   lattice-normalised variant and the HS source (Eq. 26, in mps_ppe);
!> - strain-based viscosity (strain_pair_sum): Eqs. 15-18 and the lattice-normalised variant;
!> - neighbour counts and the concentration gradient of particle shifting (not in the paper):
!>   Tanaka & Masunaga (2010), Lind et al. (2012).
!> Merging families further (the number density into the Laplacian loop with m = 0, the rate
!> into the strain loop behind a branch) was measured 5-10 % slower on those kernels.
module mps_operators
  use mps_kinds, only: dp, i8, max_dim, info_ok, info_coincident
  use mps_weight, only: weight
  implicit none
  private

  public :: number_density, gradient_standard, gradient_cmps, gradient_cmps_corrected, gradient_difference, &
            laplacian_scalar, laplacian_vector, viscous_sbv, viscous_sbv_normalised, &
            number_density_rate, number_density_rate_normalised, neighbour_count, concentration_gradient, &
            pair_in_support, pair_vector
  ! the p-hat pass of Eqs. 4-5 and 14, shared with the space-potential term (mps_free_surface_stabilisation)
  public :: minimum_neighbour_pressure, direction_sum

contains

  !> r_ij = r_j - r_i (its components beyond dim zero) and r = |r_ij|, summed in component order;
  !> dim is 2 or 3 (the Python wrappers check it).
  pure subroutine pair_vector(dim, n, pos, i, j, rij, r)
    integer(i8), intent(in) :: dim, n, i, j
    real(dp), intent(in) :: pos(dim, n)
    real(dp), intent(out) :: rij(max_dim), r
    rij(1) = pos(1, j) - pos(1, i)
    rij(2) = pos(2, j) - pos(2, i)
    if (dim == 2_i8) then
      rij(3) = 0.0_dp
      r = sqrt(rij(1) * rij(1) + rij(2) * rij(2))
    else
      rij(3) = pos(3, j) - pos(3, i)
      r = sqrt(rij(1) * rij(1) + rij(2) * rij(2) + rij(3) * rij(3))
    end if
  end subroutine pair_vector

  !> The pair skeleton of every operator loop: r_ij and r (pair_vector), and whether j lies in
  !> the support 0 < r < re of the kernel of Eq. 9. A coincident pair (r = 0 < re) is left out
  !> and raises info to info_coincident.
  pure subroutine pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
    integer(i8), intent(in) :: dim, n, i, j
    real(dp), intent(in) :: pos(dim, n), re
    real(dp), intent(out) :: rij(max_dim), r
    logical, intent(out) :: inside
    integer(i8), intent(inout) :: info
    call pair_vector(dim, n, pos, i, j, rij, r)
    inside = .false.
    if (r >= re) return
    if (r == 0.0_dp) then
      info = max(info, info_coincident)
      return
    end if
    inside = .true.
  end subroutine pair_in_support

  ! ---- kernel sums: Eqs. 8 and 6 ------------------------------------------------------------

  !> Particle number density <n>_i = sum_j w(|r_j - r_i|) (Eq. 8 with the kernel of Eq. 9).
  subroutine number_density(dim, n, pos, nnz, offsets, indices, re, nd, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: nd(n)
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
        acc = acc + weight(r, re)
      end do
      nd(i) = acc
    end do
    !$omp end parallel do
  end subroutine number_density

  !> The pair sum of Eq. 6 for the m components of a field u: total(:, i) = sum_j (u_j - u_i) w(r_ij).
  subroutine laplacian_pair_sum(dim, n, m, pos, u, nnz, offsets, indices, re, total, info)
    integer(i8), intent(in) :: dim, n, m, nnz
    real(dp), intent(in) :: pos(dim, n), u(m, n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: total(m, n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, first, last, width
    real(dp) :: rij(max_dim), r, acc(max_dim)
    logical :: inside

    info = info_ok
    ! max_dim components at a time, so that the accumulator is a fixed-size array (see mps_kinds)
    do first = 1_i8, m, max_dim
      last = min(m, first + max_dim - 1_i8)
      width = last - first + 1_i8
      !$omp parallel do schedule(static) private(k, j, rij, r, acc, inside) reduction(max:info)
      do i = 1_i8, n
        acc = 0.0_dp
        do k = offsets(i - 1_i8) + 1_i8, offsets(i)
          j = indices(k) + 1_i8
          call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
          if (.not. inside) cycle
          acc(:width) = acc(:width) + (u(first:last, j) - u(first:last, i)) * weight(r, re)
        end do
        total(first:last, i) = acc(:width)
      end do
      !$omp end parallel do
    end do
  end subroutine laplacian_pair_sum

  !> Laplacian of a scalar <lap phi>_i = 2 Ds / (n0 lambda) sum_j (phi_j - phi_i) w(r_ij) (Eq. 6).
  subroutine laplacian_scalar(dim, n, pos, phi, nnz, offsets, indices, re, n0, lambda, lap, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), phi(n), re, n0, lambda
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: lap(n)
    integer(i8), intent(out) :: info
    ! phi and lap are passed as (1, n) fields by sequence association (no copy)
    call laplacian_vector(dim, n, 1_i8, pos, phi, nnz, offsets, indices, re, n0, lambda, lap, info)
  end subroutine laplacian_scalar

  !> Laplacian of each of the m components of a field (Eq. 6 applied per component).
  subroutine laplacian_vector(dim, n, m, pos, u, nnz, offsets, indices, re, n0, lambda, lap, info)
    integer(i8), intent(in) :: dim, n, m, nnz
    real(dp), intent(in) :: pos(dim, n), u(m, n), re, n0, lambda
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: lap(m, n)
    integer(i8), intent(out) :: info
    call laplacian_pair_sum(dim, n, m, pos, u, nnz, offsets, indices, re, lap, info)
    lap = 2.0_dp * real(dim, dp) / (n0 * lambda) * lap
  end subroutine laplacian_vector

  ! ---- pressure gradients: Eqs. 4-5 and 14 ---------------------------------------------------

  !> p-hat_i = min(p_i, min_j p_j) over the j with w(r_ij) /= 0 (Eq. 5).
  subroutine minimum_neighbour_pressure(dim, n, pos, p, nnz, offsets, indices, re, p_hat, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: p_hat(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, lowest
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, lowest, inside) reduction(max:info)
    do i = 1_i8, n
      lowest = p(i)
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (inside) lowest = min(lowest, p(j))
      end do
      p_hat(i) = lowest
    end do
    !$omp end parallel do
  end subroutine minimum_neighbour_pressure

  !> The pair sum shared by Eq. 4 and Eq. 14:
  !> Ds/n0 sum_j ((p_j + s p_i) - h (p-hat_i + s p-hat_j)) / |r_ij|^2 (r_j - r_i) w(r_ij),
  !> s = 0, h = 1 for Eq. 4; s = 1, h = 1 for Eq. 14; s = 1, h = 0 for the corrected Eq. 14;
  !> s = -1, h = 0 for Eq. 4 with p-hat_i = p_i.
  subroutine pressure_pair_sum(dim, n, pos, p, s, h, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), s, h, re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    real(dp), allocatable :: p_hat(:)
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, acc(max_dim), dp_ij
    logical :: inside

    allocate(p_hat(n))
    if (h /= 0.0_dp) then
      call minimum_neighbour_pressure(dim, n, pos, p, nnz, offsets, indices, re, p_hat, info)
    else
      ! the forms without p-hat skip its pass over the pairs: h (p-hat_i + s p-hat_j) is a zero
      ! either way, and a pair term that differs in the sign of a zero leaves the sum as it was (a
      ! sum that starts at +0 is never -0), so that the gradient is the one the pass would give
      p_hat = 0.0_dp
      info = info_ok
    end if
    !$omp parallel do schedule(static) private(k, j, rij, r, acc, dp_ij, inside) reduction(max:info)
    do i = 1_i8, n
      acc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        dp_ij = (p(j) + s * p(i)) - h * (p_hat(i) + s * p_hat(j))
        acc = acc + dp_ij / (r * r) * rij * weight(r, re)
      end do
      grad(:, i) = real(dim, dp) / n0 * acc(:dim)
    end do
    !$omp end parallel do
  end subroutine pressure_pair_sum

  !> Standard MPS pressure gradient
  !> <grad p>_i = Ds/n0 sum_j (p_j - p-hat_i) / |r_ij|^2 (r_j - r_i) w(r_ij) (Eqs. 4-5).
  subroutine gradient_standard(dim, n, pos, p, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    call pressure_pair_sum(dim, n, pos, p, 0.0_dp, 1.0_dp, nnz, offsets, indices, re, n0, grad, info)
  end subroutine gradient_standard

  !> CMPS anti-symmetric pressure gradient
  !> <grad p>_i = Ds/n0 sum_j ((p_i + p_j) - (p-hat_i + p-hat_j)) / |r_ij|^2 (r_j - r_i) w(r_ij)
  !> (Eq. 14; Khayyer & Gotoh 2008): pair forces are equal, opposite and radial.
  subroutine gradient_cmps(dim, n, pos, p, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    call pressure_pair_sum(dim, n, pos, p, 1.0_dp, 1.0_dp, nnz, offsets, indices, re, n0, grad, info)
  end subroutine gradient_cmps

  !> Consistent anti-symmetric gradient (a variant, not in the paper): Eq. 14 without its p-hat
  !> terms, <grad p>_i = Ds/n0 sum_j (p_i + p_j) / |r_ij|^2 (r_j - r_i) w(r_ij).
  !> For a linear p on a lattice p - p-hat is the same constant at every particle, so the p-hat
  !> terms of Eq. 14 cancel the gradient they carry (Eq. 14 gives 0 there); without them the pair
  !> force stays equal, opposite and radial, equals Eq. 4 on a symmetric lattice, and is repulsive
  !> while p >= 0.
  subroutine gradient_cmps_corrected(dim, n, pos, p, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    call pressure_pair_sum(dim, n, pos, p, 1.0_dp, 0.0_dp, nnz, offsets, indices, re, n0, grad, info)
  end subroutine gradient_cmps_corrected

  !> First-order consistent gradient (a variant, not in the paper): Eq. 4 with
  !> p-hat_i = p_i, <grad p>_i = Ds/n0 sum_j (p_j - p_i) / |r_ij|^2 (r_j - r_i) w(r_ij).
  !> A constant pressure gives exactly 0 on any distribution, and with the corrective matrix of
  !> mps_gradient_correction in place of Ds/n0 a linear pressure gives its gradient exactly. The
  !> pair forces are neither equal and opposite nor repulsive.
  subroutine gradient_difference(dim, n, pos, p, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    call pressure_pair_sum(dim, n, pos, p, -1.0_dp, 0.0_dp, nnz, offsets, indices, re, n0, grad, info)
  end subroutine gradient_difference

  ! ---- kernel-gradient sums: Eq. 25 and Eqs. 15-18 -------------------------------------------

  !> The kernel-gradient sum of Eq. 25, (Dn/Dt)_i = sum_j -re / r_ij^3 (r_j - r_i) . (u_j - u_i)
  !> (grad_i w_ij as printed in Eq. 18, dotted with u_j - u_i).
  subroutine rate_pair_sum(dim, n, pos, u, nnz, offsets, indices, re, total, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: total(n)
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
        acc = acc - re / (r * r * r) * sum(rij(:dim) * (u(:, j) - u(:, i)))
      end do
      total(i) = acc
    end do
    !$omp end parallel do
  end subroutine rate_pair_sum

  !> The strain sum of Eqs. 15-18: sum_j S_ij . (c (r_j - r_i) / r_ij^3) with S_ij the symmetric
  !> part (Eq. 16) of the pair velocity gradient (du_a/dx_b)_ij = (u_a,j - u_a,i)/r_ij
  !> (x_b,j - x_b,i)/r_ij (Eq. 17); c = -re is grad_i w_ij as printed in Eq. 18.
  subroutine strain_pair_sum(dim, n, pos, u, nnz, offsets, indices, re, c, total, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re, c
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: total(dim, n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, a, b
    real(dp) :: rij(max_dim), r, du(dim), grad_w(dim), strain(dim, dim), acc(dim)
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, a, b, rij, r, du, grad_w, strain, acc, inside) &
    !$omp reduction(max:info)
    do i = 1_i8, n
      acc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        du = u(:, j) - u(:, i)
        do b = 1_i8, dim
          do a = 1_i8, dim
            strain(a, b) = 0.5_dp * (du(a) / r * rij(b) / r + du(b) / r * rij(a) / r)
          end do
        end do
        grad_w = c * rij(:dim) / (r * r * r)
        acc = acc + matmul(strain, grad_w)
      end do
      total(:, i) = acc
    end do
    !$omp end parallel do
  end subroutine strain_pair_sum

  !> Rate of the particle number density for a velocity field (Eqs. 24-25):
  !> (Dn/Dt)_i = sum_j -re / r_ij^3 (r_j - r_i) . (u_j - u_i).
  subroutine number_density_rate(dim, n, pos, u, nnz, offsets, indices, re, rate, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: rate(n)
    integer(i8), intent(out) :: info
    call rate_pair_sum(dim, n, pos, u, nnz, offsets, indices, re, rate, info)
  end subroutine number_density_rate

  !> Lattice-normalised Dn/Dt (a variant, not in the paper): Eq. 25 scaled so that a linear
  !> velocity on the square/cubic lattice gives exactly -n0 div u,
  !> (Dn/Dt)_i = -(dim n0 / sum_lattice 1/r) sum_j (r_j - r_i) . (u_j - u_i) / r_ij^3.
  !> For u = G r the printed sum is -re tr(G) sum_lattice 1/r / dim, which equals -n0 tr(G) only in
  !> the continuum limit. sum_inv_r comes from lattice_inverse_distance_sum.
  subroutine number_density_rate_normalised(dim, n, pos, u, nnz, offsets, indices, re, n0, sum_inv_r, rate, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re, n0, sum_inv_r
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: rate(n)
    integer(i8), intent(out) :: info
    call number_density_rate(dim, n, pos, u, nnz, offsets, indices, re, rate, info)
    rate = real(dim, dp) * n0 / (re * sum_inv_r) * rate
  end subroutine number_density_rate_normalised

  !> Strain-based viscous term, exactly as printed (Eqs. 15-18; Khayyer & Gotoh 2008):
  !> (nu lap u)_i = 1/(rho n0) sum_j T_ij . grad_i w_ij with T_ij = 2 mu S_ij, i.e.
  !> 2 nu / n0 sum_j S_ij . grad_i w_ij, where (du_a/dx_b)_ij = (u_a,j - u_a,i)/r_ij (x_b,j - x_b,i)/r_ij
  !> (Eq. 17), S_ij its symmetric part (Eq. 16) and grad_i w_ij = -re (r_j - r_i) / r_ij^3 (Eq. 18).
  subroutine viscous_sbv(dim, n, pos, u, nnz, offsets, indices, re, n0, nu, visc, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re, n0, nu
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: visc(dim, n)
    integer(i8), intent(out) :: info
    call strain_pair_sum(dim, n, pos, u, nnz, offsets, indices, re, -re, visc, info)
    visc = 2.0_dp * nu / n0 * visc
  end subroutine viscous_sbv

  !> Lattice-normalised strain-based viscous term (a variant, not in the paper):
  !> (nu lap u)_i = 2 nu / n_S sum_j S_ij . grad_i w_ij with the true kernel derivative
  !> grad_i w_ij = +re (r_j - r_i) / r_ij^3 (d w(|r_j - r_i|) / d r_i; Eq. 18 prints the opposite
  !> sign) and n_S = (dim + 3) / (2 dim (dim + 2)) re sum_lattice 1/r in place of n0 (Eq. 15).
  !> n_S is what Eqs. 15-17 give for a divergence-free quadratic velocity on a lattice whose fourth
  !> moment sum r_a r_b r_c r_d / r^5 is replaced by its isotropic part; in the continuum
  !> n_S = (dim + 3) / (2 (dim + 2)) n0. sum_inv_r comes from lattice_inverse_distance_sum.
  subroutine viscous_sbv_normalised(dim, n, pos, u, nnz, offsets, indices, re, sum_inv_r, nu, visc, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), u(dim, n), re, sum_inv_r, nu
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: visc(dim, n)
    integer(i8), intent(out) :: info
    real(dp) :: n_s
    call strain_pair_sum(dim, n, pos, u, nnz, offsets, indices, re, re, visc, info)
    n_s = real(dim + 3_i8, dp) / real(2_i8 * dim * (dim + 2_i8), dp) * re * sum_inv_r
    visc = 2.0_dp * nu / n_s * visc
  end subroutine viscous_sbv_normalised

  ! ---- free surface and shifting (not in Gotoh & Khayyer 2008) ------------------------------

  !> Neighbour count N_i = #{j : 0 < r_ij < re}, the second free-surface criterion of Tanaka &
  !> Masunaga (2010): a sheared interior particle keeps its neighbours while its number density
  !> dips, a surface particle has lost about half of them.
  subroutine neighbour_count(dim, n, pos, nnz, offsets, indices, re, count, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    integer(i8), intent(out) :: count(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j, acc
    real(dp) :: rij(max_dim), r
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, acc, inside) reduction(max:info)
    do i = 1_i8, n
      acc = 0_i8
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (inside) acc = acc + 1_i8
      end do
      count(i) = acc
    end do
    !$omp end parallel do
  end subroutine neighbour_count

  !> Concentration gradient of particle shifting (Lind et al. 2012, written with the MPS kernel):
  !> grad C_i = Ds/n0 sum_j w(r_ij) (r_j - r_i) / r_ij^2, the MPS gradient (Eq. 4 form) of a
  !> concentration 1 carried by every particle (fluid, wall and dummy). Zero in the interior of a
  !> uniform lattice (the pairs cancel); at a free surface it points into the fluid, towards the
  !> neighbours. The shift dr = -A l0 |u| dt grad C (mpsval.method.step) moves particles down it.
  subroutine concentration_gradient(dim, n, pos, nnz, offsets, indices, re, n0, grad, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re, n0
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: grad(dim, n)
    integer(i8), intent(out) :: info
    call direction_sum(dim, n, pos, nnz, offsets, indices, re, 2_i8, real(dim, dp) / n0, grad, info)
  end subroutine concentration_gradient

  !> The kernel-weighted sum of neighbour directions, total(:, i) = factor sum_j w(r_ij)
  !> (r_j - r_i) / r_ij^power over every neighbour within re, power 1 or 2: the pair loop of the
  !> concentration gradient (power 2, factor Ds/n0) and of the asymmetry vector of the
  !> particle-distribution free-surface criterion (power 1, factor 1/n0; mps_surface_asymmetry).
  subroutine direction_sum(dim, n, pos, nnz, offsets, indices, re, power, factor, total, info)
    integer(i8), intent(in) :: dim, n, nnz, power
    real(dp), intent(in) :: pos(dim, n), re, factor
    integer(i8), intent(in) :: offsets(0:n), indices(nnz)
    real(dp), intent(out) :: total(dim, n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, acc(max_dim), scale
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, acc, inside, scale) reduction(max:info)
    do i = 1_i8, n
      acc = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        scale = weight(r, re) / r
        if (power == 2_i8) scale = scale / r
        acc = acc + scale * rij
      end do
      total(:, i) = factor * acc(:dim)
    end do
    !$omp end parallel do
  end subroutine direction_sum

end module mps_operators
