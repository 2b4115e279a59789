!> Free-surface stabilisation by space potential particles (after Tsuruta, Khayyer &
!> Gotoh 2015, Int. J. Comput. Fluid Dyn. 29, whose formulas are not available here: what public
!> MPS codes show is that the particles short of a full neighbourhood get particles of the
!> atmosphere, at its pressure, beside them for the pressure gradient). The form below is derived
!> here; none of it is taken from the paper.
!>
!> Every pressure gradient of mps_operators is Ds/n0 sum_j f_ij e_ij with e_ij = w_ij r_ij/|r_ij|^2
!> (r_ij = r_j - r_i) and the pair factor f_ij = (p_j + s p_i) - h (p-hat_i + s p-hat_j): s = 0,
!> h = 1 for Eqs. 4-5, s = h = 1 for Eq. 14, s = 1, h = 0 for Eq. 14 without p-hat. Near a free
!> surface part of the support of i is empty. Space potential particles fill that void with
!> particles at the atmospheric pressure p_s. They need not be placed: where the full support is
!> point-symmetric (the lattice) sum_{all j} e_ij = 0, so the void's kernel sum is -d_i with
!> d_i = sum_{present j} e_ij, and the void adds Ds/n0 f_is (-d_i), f_is the pair factor with p_j =
!> p_s and p-hat_j = p-hat_s. The atmosphere also lowers the minimum p-hat_k of every particle k
!> whose support reaches it to min(p-hat_k, p_s).
module mps_free_surface_stabilisation
  use mps_kinds, only: dp, i8, max_dim, info_ok
  use mps_weight, only: weight
  use mps_operators, only: pair_in_support, minimum_neighbour_pressure
  use mps_ppe, only: role_unknown, role_dirichlet
  implicit none
  private

  public :: space_potential_receivers, space_potential_gradient

contains

  !> The particles whose support reaches into the void above a free surface: receives_i = 1 for a
  !> free-surface (Dirichlet) particle, and for a PPE unknown with at least one Dirichlet neighbour
  !> within re (the first interior layer); 0 otherwise. An interior particle of a disordered bulk
  !> also has d_i /= 0, from disorder rather than from a void, and gets no term (derived here).
  subroutine space_potential_receivers(dim, n, pos, role, nnz, offsets, indices, re, receives, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), re
    integer(i8), intent(in) :: role(n), offsets(0:n), indices(nnz)
    integer(i8), intent(out) :: receives(n)
    integer(i8), intent(out) :: info
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r
    logical :: inside

    info = info_ok
    !$omp parallel do schedule(static) private(k, j, rij, r, inside) reduction(max:info)
    do i = 1_i8, n
      receives(i) = 0_i8
      if (role(i) == role_dirichlet) then
        receives(i) = 1_i8
      else if (role(i) == role_unknown) then
        do k = offsets(i - 1_i8) + 1_i8, offsets(i)
          j = indices(k) + 1_i8
          if (role(j) /= role_dirichlet) cycle
          call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
          if (inside) then
            receives(i) = 1_i8
            exit
          end if
        end do
      end if
    end do
    !$omp end parallel do
  end subroutine space_potential_receivers

  !> The space-potential term to add to the pressure gradient of the form (s, h) (derived here):
  !> term_i = Ds/n0 [ m_i ((p_s + s p_i) - h (p-hat_i + s p_s)) (-d_i)
  !>                  + h s sum_j m_j max(p-hat_j - p_s, 0) e_ij ],
  !> d_i = sum_j e_ij, e_ij = w_ij r_ij/|r_ij|^2, p-hat the minimum of Eq. 5 over the particles
  !> present and m = receives. The first part is the void's own pairs with p-hat_s = p_s (Eq. 5
  !> counts the particle's own pressure, and the pressures beside the atmosphere are not below it
  !> once negative pressure is clipped); the lowering of p-hat_i to min(p-hat_i, p_s) cancels
  !> between the present pairs and the void's. The second part is that lowering at the receiving
  !> neighbours j in Eq. 14's p-hat_j; it vanishes whenever every receiver has a neighbour at p_s
  !> (a Dirichlet particle). Per form: Eqs. 4-5 get (p_s - p-hat_i)(-d_i), zero while a neighbour
  !> sits at p_s; Eq. 14 gets (p_i - p-hat_i)(-d_i); Eq. 14 without p-hat gets (p_i + p_s)(-d_i),
  !> which cancels its spurious p_i d_i, the outward push at a support deficit. With these, the
  !> gradient of the truncated cloud plus the term equals the gradient with the atmosphere's
  !> particles present wherever the full support is point-symmetric. A row whose term is zero
  !> whatever its pairs (m_i = 0 and h s = 0) is not visited, nor its coincident pairs reported.
  subroutine space_potential_gradient(dim, n, pos, p, receives, nnz, offsets, indices, re, n0, own_weight, &
                                      minimum_weight, p_s, term, info)
    integer(i8), intent(in) :: dim, n, nnz
    real(dp), intent(in) :: pos(dim, n), p(n), re, n0, own_weight, minimum_weight, p_s
    integer(i8), intent(in) :: receives(n), offsets(0:n), indices(nnz)
    real(dp), intent(out) :: term(dim, n)
    integer(i8), intent(out) :: info
    real(dp), allocatable :: p_hat(:)
    integer(i8) :: i, k, j
    real(dp) :: rij(max_dim), r, e(dim), deficit(dim), lowered(dim), void_factor
    logical :: inside

    allocate(p_hat(n))
    if (minimum_weight /= 0.0_dp) then
      call minimum_neighbour_pressure(dim, n, pos, p, nnz, offsets, indices, re, p_hat, info)
    else
      p_hat = p
      info = info_ok
    end if
    !$omp parallel do schedule(static) private(k, j, rij, r, e, deficit, lowered, void_factor, inside) &
    !$omp reduction(max:info)
    do i = 1_i8, n
      ! a row that receives nothing has no term but the lowering part, which h s = 0 weighs by 0 (a
      ! signed zero before, which leaves the gradient it is added to as it was)
      if (receives(i) == 0_i8 .and. minimum_weight * own_weight == 0.0_dp) then
        term(:, i) = 0.0_dp
        cycle
      end if
      deficit = 0.0_dp
      lowered = 0.0_dp
      do k = offsets(i - 1_i8) + 1_i8, offsets(i)
        j = indices(k) + 1_i8
        call pair_in_support(dim, n, pos, i, j, re, rij, r, inside, info)
        if (.not. inside) cycle
        e = weight(r, re) / (r * r) * rij(:dim)
        deficit = deficit + e
        if (receives(j) /= 0_i8) lowered = lowered + max(p_hat(j) - p_s, 0.0_dp) * e
      end do
      void_factor = 0.0_dp
      if (receives(i) /= 0_i8) void_factor = (p_s + own_weight * p(i)) - minimum_weight * (p_hat(i) + own_weight * p_s)
      term(:, i) = real(dim, dp) / n0 * (-void_factor * deficit + minimum_weight * own_weight * lowered)
    end do
    !$omp end parallel do
  end subroutine space_potential_gradient

end module mps_free_surface_stabilisation
