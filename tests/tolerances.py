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
# Scaling laws hold to rounding.
EXACT = 1e-10
# Autodiff vs central finite differences (step 1e-4 relative, error ~ h^2 ~ 1e-8 plus rounding).
GRAD_VS_FD = 1e-5
# FFT dipole estimator vs the direct pair loop on a 10^3 box: same sums, FFT rounding only.
FFT_VS_PAIRS = 1e-10
# Autodiff Fisher vs central finite differences of the same model (step 1e-4 relative):
# the 1e-4, in units of sqrt(F_ii F_jj).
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
# The one-sided data response (sizes/calibration.py) of the power-law population against its
# analytic 1 - 2 alpha, and each one-sided difference against the analytic curve: the
# issue's 1e-3; measured 1e-4 to 8e-4 (Sobol sampling with 2^19 galaxies, quadratic in k).
ANALYTIC_RESPONSE = 1e-3
# The data response against two-sided injection into the deep truth, and a calibrated
# estimator's response against the injected truth: pulls in units of the errors combined in
# quadrature (both bootstrap errors), the 3 sigma.
RESPONSE_VS_INJECTION_SIGMA = 3.0
