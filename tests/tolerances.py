"""Named tolerances, one per checked quantity, with the reason for each."""

# Background vs CAMB 2.0.5 (same radiation content, massless neutrinos): the quadrature is
# exact to 1e-9; the issue asks for 1e-4.
DISTANCE_VS_CAMB = 1e-6
# Growth: RK4 with 400 steps vs CAMB's sigma8(z) ratios and f sigma8 (scale-averaged
# over the 8 Mpc/h top hat, where baryons lag CDM slightly): measured 1e-6 (D), 2.4e-5 (f).
GROWTH_D_VS_CAMB = 1e-5
GROWTH_F_VS_CAMB = 1e-4
# sigma_8 of the returned EH spectrum, by scipy quad: normalisation integral converged.
SIGMA8 = 1e-6
# k-integrals vs the adaptive quad reference (tests/reference.py), relative per element.
# Elements whose correlation |C_ij|/sqrt(C_ii C_jj) is below FLOOR_CORR are compared on the
# scale FLOOR_CORR sqrt(C_ii C_jj) instead, i.e. to 1e-5 in correlation units: far
# off-diagonal Xi_2 elements are ~1e-4 of the diagonal and lose ~0.4% of themselves to
# the k_max = 10 h/Mpc cut (their tail oscillates as cos(k (d - d')) and is not in the
# grid's tail nodes), which moves no S/N by more than 1e-7.
SIGNAL_VS_QUAD = 1e-4
COV_VS_QUAD = 1e-4
FLOOR_CORR = 0.1
# The forecast's k-integrals with the smooth factor interpolated from the smooth nodes
# (quadrature.py) against the direct rule on all 4192 nodes, per integral relative to its
# largest element: measured <= 5e-6 (1e-5 for the octupole under the Jennings fit, whose
# switch at 0.01 h/Mpc the segments hold one-sidedly); 2e-5 keeps the forecast at the 1e-4
# the reference checks hold, and a wrong stencil or a missing weight is >= 1e-3.
SMOOTH_VS_DIRECT = 2e-5
# Scaling laws hold to rounding.
EXACT = 1e-10
# Autodiff vs central finite differences (step 1e-4 relative, error ~ h^2 ~ 1e-8 plus rounding).
GRAD_VS_FD = 1e-5
# FFT dipole estimator vs the direct pair loop on a 10^3 box: same sums, FFT rounding only.
FFT_VS_PAIRS = 1e-10
# Autodiff Fisher vs central finite differences of the same model (step 1e-4 relative):
# the required 1e-4, in units of sqrt(F_ii F_jj).
FISHER_VS_FD = 1e-4
# halofit (Takahashi et al. 2012) vs CAMB 2.0.5's, same linear P(k): same formulae, the
# difference is sigma(R)'s quadrature and CAMB's interpolation; measured 5.2e-5 at 0.01 <= k <= 5.
HALOFIT_VS_CAMB = 1e-4
# An imaging description's 5-sigma (or its source's S/N) depth computed from its own numbers
# vs the published depth, mag: published depths are medians over a footprint's seeing, sky
# and airmass, the files hold nominal values, and the PSF model is Kolmogorov rather than
# the measured profile; measured 0.05-0.21 mag. 0.25 mag still catches a factor 2 in the
# visits or exposure time (0.38 mag) and a zero point for ADU instead of e- (>= 0.2 mag at
# gain >= 1.5 where sky-limited, 0.4 where source-limited).
DEPTH_VS_PUBLISHED_MAG = 0.25
# The one-sided data response (sizes/estimators/calibration.py) of the power-law population against its
# analytic 1 - 2 alpha, and each one-sided difference against the analytic curve: the
# required 1e-3; measured 1e-4 to 8e-4 (Sobol sampling with 2^19 galaxies, quadratic in k).
ANALYTIC_RESPONSE = 1e-3
# The data response against two-sided injection into the deep truth: pulls in units of the
# paired bootstrap error of their difference (tests/paired.py), the required 3 sigma; where a
# check still combines two bootstrap errors in quadrature (examples/kappa_calibration.py,
# the hidden halves), the same 3 of that, which counts shared galaxies twice.
RESPONSE_VS_INJECTION_SIGMA = 3.0
# The full-sky tensor algebra (wide_angle.pair_terms with J1, J3 on the package's k-grid) vs
# a brute-force plane-wave integral over k directions (96 x 96) and the same k nodes, for a
# pair 0.5 rad wide: 1e-5 catches a wrong 1/5 or a sign of any term (> 1e-2).
WIDE_ANGLE_BRUTE_FORCE = 1e-5
# The (d/r)^2 coefficients of the full-sky dipole at d/r <= 0.02 against the series of
# docs/physics.md section 1 with a1, a2 by finite differences (h = 1e-3 r): the eps^4 terms
# are 4e-4 of the eps^2 ones at d/r = 0.02, the differences 1e-6; measured 1e-4 at 10 Mpc/h.
WIDE_ANGLE_SERIES = 2e-3
# The camb-emu P(k) against CAMB 2.0.5 (power.py, data/make_power_emulator.py), max over
# k = 1e-3 - 1 h/Mpc: at the fiducial the fit's residual (measured 8.5e-4; the issue asks
# 0.5%); +-5 sigma of Planck 2018 in one parameter at a time and the
# generator's 24 random cosmologies in the +-5 sigma box (measured 2.5e-3; the issue asks 1%);
# the whole +-10 sigma box it was fitted in (measured 1.1e-2, at its corners: the residual
# BAO wiggles of EH shift with the sound horizon, which a quadratic does not follow).
EMULATOR_VS_CAMB_FIDUCIAL = 5e-3
EMULATOR_VS_CAMB_5_SIGMA = 1e-2
EMULATOR_VS_CAMB_BOX = 1.5e-2
# Against COFFE 3.0.1 (tests/dipole/test_coffe.py, slow): the l = 1 coefficient at
# z = 0.15, 0.35 and d = 10-300 Mpc/h. Same P(k) table, flat sky: COFFE's growth ODE leaves
# out radiation (1e-4 in f and D); the issue asks 5e-4. Full sky in COFFE's coordinates:
# the required 1e-3; the octupole to 1e-3 of the dipole. End to end (camb-emu vs COFFE's
# CLASS, full sky): the required 0.5% (CAMB vs CLASS differ by ~0.1-0.2% in P(k)).
COFFE_FLAT = 5e-4
COFFE_FULL = 1e-3
COFFE_OCTUPOLE = 1e-3
COFFE_END_TO_END = 5e-3
# The catalogue estimator's grid (FFT) pair sums against the k-d tree pair count with every
# object at a cell centre: the same pairs and the same mu, FFT rounding only (sums of
# ~1e5 terms of either sign, relative to the largest |sum|).
GRID_VS_PAIRS = 1e-10
# The cell-list pair count (sky/pairs.py) against the k-d tree oracle (tests/oracles): the
# same pairs, the same bin edges, sums of a few 1e5 terms in another order (relative to
# the largest |sum|; measured 1.3e-14).
PAIRS_VS_ORACLE = 1e-12
# The catalogue estimator's pair sums against the periodic-box estimator on a zero-padded
# box seen from 1e9 Mpc/h: the lines of sight differ from the box axis by < 3e-7 rad.
CATALOGUE_VS_BOX = 1e-6
# comoving distance by the measurement's interpolated table against the direct integral,
# Mpc/h: the interpolation error bound is 2e-5 Mpc/h (sky/geometry.py).
DISTANCE_TABLE_MPC_H = 1e-4


def variance_ratio_window(n_realisations: int, p: float = 1e-3) -> tuple[float, float]:
    """The interval that a variance estimated from ``n_realisations`` Gaussian draws, over
    the true one, leaves with probability ``p`` (two-sided): chi^2_{n-1} / (n - 1) between
    its p/2 and 1 - p/2 quantiles (0.52-1.69 for 64 realisations at p = 1e-3). A mean of
    such ratios over correlated separations is no wider, so the window holds for it too.
    A model the window excludes is wrong at that probability."""
    from scipy.stats import chi2

    dof = n_realisations - 1
    return float(chi2.ppf(p / 2, dof) / dof), float(chi2.ppf(1 - p / 2, dof) / dof)
