"""Exact Gaussian predictions for the gridded estimator: the analytic signal and covariance
evaluated on the box's own lattice of modes and lags.

The continuum forecast (signal.py, covariance.py) integrates over all k; a box resolves
only the lattice modes below the Nyquist frequency pi/l_p and the lattice lags in each
separation bin. Writing the estimator as xi_hat(d) = sum_r W_d(r) C(r) / n_cells with
W_d(r) = norm_d n_cells cos(beta) [r in bin d] (estimator.py), and with lattice spectra
S_XY(k) = <X_k Y_k^*> / n_cells (FFT conventions of simulate.py),

    E[xi_hat(d)]      = sum_r W_d(r) xi_lat(r),      xi_lat = IFFT[S_Delta,kappa]
    Cov[xi_hat(d, d')] = n_cells^-2 sum_k w_d(k) w_d'(k) [S_DD S_kk + |S_Dk|^2]

where W_hat_d(k) = sum_r W_d(r) e^{ikr} = i w_d(k) (W_d is odd in r) and S_Dk = i g(k)
with g = (b + f mu^2) A (k_z/k^2) P_m / l_p^3. This is the same Gaussian expression as the
continuum C(d, d') of docs/physics.md section 2 with the integral over k replaced by the
lattice sum, exact for Gaussian fields with white noise. Noise enters as per-cell
variances: shot noise 1/(nbar l_p^3) in Delta, and kappa noise N_kappa / l_p^3.
"""

from __future__ import annotations

import numpy as np

from jaxdipole.validation.estimator import SeparationBins
from jaxdipole.validation.simulate import Box, FieldParams, LatticePower, doppler_amplitude


def lattice_spectra(box: Box, lp: LatticePower, params: FieldParams, kappa_noise_var, shot_var):
    """(S_DD, S_kk, g) on the rfft lattice; the noise arguments are per-cell variances."""
    p_cell = np.asarray(lp.p_mpc3_h3) / box.l_p_mpc_h**3
    kaiser = float(params.b) + float(params.f) * np.asarray(lp.mu2)
    amp = float(doppler_amplitude(params))
    odd = np.asarray(lp.kz_over_k2)
    nonzero = np.asarray(lp.p_mpc3_h3) > 0  # the k = 0 mode is fixed: no noise there either
    s_dd = kaiser**2 * p_cell + shot_var * nonzero
    s_kk = (amp * odd) ** 2 * p_cell + kappa_noise_var * nonzero
    g = kaiser * amp * odd * p_cell
    return s_dd, s_kk, g


def _bin_weights(box: Box, bins: SeparationBins, normalisation: str):
    """W_d(r) on the full lag grid, one bin at a time."""
    norm = np.asarray(bins.norm_counted if normalisation == "counted" else bins.norm_paper)
    idx, cos_b, start = (np.asarray(a) for a in (bins.lag_index, bins.lag_cos_beta, bins.bin_start))
    for i in range(norm.shape[0]):
        w = np.zeros(box.n_cells)
        sl = slice(start[i], start[i + 1])
        w[idx[sl]] = cos_b[sl] * norm[i] * box.n_cells
        yield w.reshape(box.shape)


def lattice_mean(box: Box, bins: SeparationBins, g, normalisation: str = "counted"):
    """E[xi_hat(d)] [n_d] for the cross spectrum S_Dk = i g."""
    xi_lat = np.fft.irfftn(1j * g, s=box.shape, axes=(0, 1, 2))
    return np.array([np.sum(w * xi_lat) for w in _bin_weights(box, bins, normalisation)])


def mode_multiplicity(box: Box):
    """How many full-grid modes each rfft mode stands for (k_z = 0 and Nyquist once)."""
    m = np.full(box.n_side // 2 + 1, 2.0)
    m[0] = m[-1] = 1.0
    return m


def lattice_covariance(
    box: Box, bins: SeparationBins, s_dd, s_kk, g, normalisation: str = "counted"
):
    """Cov[xi_hat(d), xi_hat(d')] [n_d, n_d] for Gaussian fields with these spectra."""
    w = np.stack(
        [-np.imag(np.fft.rfftn(wr)).ravel() for wr in _bin_weights(box, bins, normalisation)]
    )
    t = ((s_dd * s_kk + g**2) * mode_multiplicity(box)).ravel()
    return (w * t) @ w.T / box.n_cells**2


def lattice_monopole_cross(box: Box, bins: SeparationBins, s_dd, g):
    """(Cov[xi_0, xi_0], Cov[xi_0(d), xi_dip(d')]) [n_d, n_d] on the lattice, Gaussian fields.

    xi_hat_0 = (1/n_cells) sum_r W_0(r) C_DD(r) with W_0 = [r in bin] / count (the mean
    over pairs); its transform U_0 is real and even. Wick's theorem gives
    Var = 2 n_cells^-2 sum_k U_0 U_0' S_DD^2 and Cov = -2 n_cells^-2 sum_k U_0 w g S_DD.
    """
    idx, start = np.asarray(bins.lag_index), np.asarray(bins.bin_start)
    u = []
    for i in range(len(start) - 1):
        w0 = np.zeros(box.n_cells)
        w0[idx[start[i] : start[i + 1]]] = 1.0 / (start[i + 1] - start[i])
        u.append(np.real(np.fft.rfftn(w0.reshape(box.shape))).ravel())
    u = np.stack(u)
    w = np.stack([-np.imag(np.fft.rfftn(wr)).ravel() for wr in _bin_weights(box, bins, "counted")])
    m = mode_multiplicity(box)
    var = (u * (2 * s_dd**2 * m).ravel()) @ u.T / box.n_cells**2
    cross = -(u * (2 * g * s_dd * m).ravel()) @ w.T / box.n_cells**2
    return var, cross
