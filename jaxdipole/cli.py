"""Command line: ``jaxdipole forecast``, ``fisher``, ``optimise``, ``validate`` and ``sizes``."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from jaxdipole.dipole.covariance import NOISE_MODELS
from jaxdipole.sizes.measure import GALIGHT_MODES, MEASURERS
from jaxdipole.survey import PRESETS, ConfigError


def _parser():
    p = argparse.ArgumentParser(prog="jaxdipole", description="Doppler magnification dipole forecasts")
    sub = p.add_subparsers(dest="command", required=True)
    f = sub.add_parser("forecast", help="signal, covariance and S/N for a survey")
    src = f.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, help=f"built-in survey (default {PRESETS[0]}; one of {', '.join(PRESETS)})")
    src.add_argument("--config", default=None, help="TOML survey file (keys in docs/conventions.md)")
    f.add_argument(
        "--noise", default="galaxy", choices=NOISE_MODELS,
        help="kappa noise power: galaxy (default, sigma^2/nbar, what Poisson-galaxy simulations show: "
        "jaxdipole validate) or cell (the paper's, sigma^2 l_p^3)",
    )
    f.add_argument("--kappa-shot", action="store_true", help="add the kappa-signal x shot-noise term the paper drops")
    f.add_argument("--power", default="eh", choices=("eh", "camb"), help="linear P(k): Eisenstein-Hu or CAMB (needs the camb extra)")
    f.add_argument("--shell-width", type=float, default=None, help="average j1 over separation shells of this width [Mpc/h]; default: paper convention")
    f.add_argument("--sigma-kappa", default=None, help="sigma_kappa.json from jaxdipole sizes: its sigma_kappa,total per bin")
    f.add_argument("--out", default="forecast_out", help="output folder (default: forecast_out)")
    f.add_argument("--no-figures", action="store_true", help="skip the figures")

    fi = sub.add_parser("fisher", help="Fisher errors on f per bin and on gamma: dipole, clustering, both")
    src = fi.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, help=f"built-in survey (default {PRESETS[0]})")
    src.add_argument("--config", default=None, help="TOML survey file")
    fi.add_argument("--noise", default="galaxy", choices=NOISE_MODELS, help="kappa noise model (default galaxy)")
    fi.add_argument("--b-prior", type=float, default=0.1, help="fractional Gaussian prior on b for the dipole alone (default 0.1)")
    fi.add_argument("--no-cross", action="store_true", help="drop the clustering-dipole cross-covariance")
    fi.add_argument("--cov-term", action="store_true", help="add (1/2) Tr(C^-1 dC C^-1 dC) (see docs/fisher.md)")
    fi.add_argument("--kappa-shot", action="store_true", help="add Xi_4 to the dipole covariance")
    fi.add_argument("--out", default="fisher_out", help="output folder (default fisher_out)")
    fi.add_argument("--no-figures", action="store_true", help="skip the ellipse figure")

    op = sub.add_parser("optimise", help="survey design by gradients (optax): magnitude limit vs area at fixed spectra")
    src = op.add_mutually_exclusive_group()
    src.add_argument("--preset", default=None, help=f"built-in survey (default {PRESETS[0]})")
    src.add_argument("--config", default=None, help="TOML survey file (its z bins must start at z >= 0.1)")
    op.add_argument("--objective", default="snr", choices=("snr", "sigma_f", "sigma_gamma"),
                    help="maximise the combined S/N (default), or minimise sigma(f)/f in --f-bin, or sigma(gamma)")
    op.add_argument("--f-bin", type=int, default=0, help="redshift bin of --objective sigma_f (default 0)")
    op.add_argument("--probe", default="dipole", choices=("dipole", "both"), help="for sigma_f/sigma_gamma: dipole (with --b-prior) or dipole+clustering")
    op.add_argument("--b-prior", type=float, default=0.1, help="fractional Gaussian prior on each b (default 0.1)")
    op.add_argument("--noise", default="galaxy", choices=NOISE_MODELS, help="kappa noise model (default galaxy)")
    op.add_argument("--free-lp", action="store_true", help="also optimise the cell size l_p (refused under --noise cell)")
    op.add_argument("--free-edges", action="store_true", help="also move the inner redshift bin edges (outer edges fixed)")
    op.add_argument("--min-width", type=float, default=0.02, help="narrowest redshift bin with --free-edges (default 0.02)")
    op.add_argument("--area-max", type=float, default=18000.0, help="largest area allowed, deg^2 (default 18000, LSST's footprint)")
    op.add_argument("--m-max", type=float, default=21.0, help="faintest r limit allowed (default 21)")
    op.add_argument("--steps", type=int, default=150, help="optax Adam steps (default 150)")
    op.add_argument("--lr", type=float, default=0.1, help="Adam learning rate (default 0.1)")
    op.add_argument("--grid", type=int, default=25, help="points of the vmap grid-scan check (default 25)")
    op.add_argument("--out", default="optimise_out", help="output folder (default optimise_out)")
    op.add_argument("--no-figures", action="store_true", help="skip the convergence figure")

    sz = sub.add_parser("sizes", help="size-noise stage: sigma_kappa per bin from a catalogue and LSST Y1 stamps")
    sz.add_argument("--catalogue", default="mock",
                    help="galaxy catalogue (.csv, .fits, .h5, .parquet), or 'mock' for the built-in BGS-like mock (default)")
    sz.add_argument("--columns", default="identity", help="column mapping: identity (z, mag_g, mag_r, mag_z, r_half_arcsec) or cosmodc2")
    sz.add_argument("--n-galaxies", type=int, default=10_000, help="galaxies to image (default 10000)")
    sz.add_argument("--measurer", default="jaxfit", choices=MEASURERS,
                    help="size measurer: jaxfit (default, Sersic fit in JAX), hsm (calibrated moments, fastest), galight")
    sz.add_argument("--galight-cutout", type=float, default=0.5,
                    help="fraction of the stamp side galight fits (default 0.5, +-6 R; 1 = whole stamp, 2-4x slower)")
    sz.add_argument("--galight-mode", default="polished", choices=GALIGHT_MODES,
                    help="polished (default): every pixel supersampled, PSO refined by a simplex; paper: galight as it comes")
    sz.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    sz.add_argument("--scheduler", default=None, help="Dask scheduler address (tcp://host:8786): run the chunks on that cluster")
    sz.add_argument("--chunk", type=int, default=50, help="galaxies per file written (default 50)")
    sz.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    sz.add_argument("--sersic-n", type=float, default=1.5, help="Sersic index of the stamps (default 1.5; the paper also tries 4)")
    sz.add_argument("--no-stamps", action="store_true", help="do not keep the images and rms maps")
    sz.add_argument("--no-figures", action="store_true", help="skip the figures")
    sz.add_argument("--mag-cell", type=float, default=0.1, help="m_r width of the intrinsic-scatter cells (default 0.1)")
    sz.add_argument("--z-cell", type=float, default=0.01, help="z width of the intrinsic-scatter cells (default 0.01)")
    sz.add_argument("--out", default="sizes_out", help="output folder; rerunning resumes (default sizes_out)")
    sz.add_argument("--no-progress", action="store_true", help="no progress bar")

    v = sub.add_parser("validate", help="Gaussian-box simulations against the analytic signal and covariance")
    v.add_argument("--preset", default=PRESETS[0], help=f"survey whose bins are simulated (default {PRESETS[0]})")
    v.add_argument("--bins", default=None, help="comma-separated redshift-bin indices (default 0,2: nbar l_p^3 ~ 1 and ~ 0.07)")
    v.add_argument("--n-side", type=int, default=None, help="cells per box side (default 128: a 512 Mpc/h box)")
    v.add_argument("--realisations", type=int, default=None, help="boxes per bin (default 200)")
    v.add_argument("--d-max", type=float, default=None, help="largest separation [Mpc/h] (default 250; < half the box)")
    v.add_argument("--chunk", type=int, default=None, help="boxes per file written (default 10)")
    v.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    v.add_argument("--counts", default="unclustered", choices=("unclustered", "clustered"),
                   help="galaxy counts: Poisson about nbar (default) or about nbar (1 + Delta), clipped at 0")
    v.add_argument("--quick", action="store_true", help="small try: 32^3 cells, d <= 60 Mpc/h, 50 boxes")
    v.add_argument("--out", default="validate_out", help="output folder; rerunning resumes (default validate_out)")
    v.add_argument("--no-figures", action="store_true", help="skip the figures")
    v.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _load_survey(args):
    from jaxdipole.cosmology import PLANCK18_PAPER
    from jaxdipole.survey import load_config, load_preset

    if args.config:
        return load_config(args.config)
    return load_preset(args.preset or PRESETS[0], PLANCK18_PAPER), PLANCK18_PAPER


def _fisher(args):
    from jaxdipole.fisher.report import format_fisher_table, plot_ellipses, run_fisher, write_fisher_outputs

    survey, cosmo = _load_survey(args)
    res = run_fisher(survey, cosmo, noise=args.noise, b_prior_frac=args.b_prior, cross=not args.no_cross,
                     cov_term=args.cov_term, kappa_shot=args.kappa_shot)
    print(format_fisher_table(res, survey))
    paths = write_fisher_outputs(args.out, res)
    if not args.no_figures:
        from pathlib import Path

        plot_ellipses(res, Path(args.out) / "fisher_ellipses.png")
        paths.append(Path(args.out) / "fisher_ellipses.png")
    print("wrote " + ", ".join(str(p) for p in paths[:2]) + f" and {len(paths) - 2} more in {args.out}")
    return 0


def _sizes(args):
    from jaxdipole.sizes.run import SizesConfig, run_sizes

    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"option '--workers' = {args.workers}: must be >= 1")
    config = SizesConfig(catalogue=args.catalogue, columns=args.columns, n_galaxies=args.n_galaxies, measurer=args.measurer,
                         seed=args.seed, chunk=args.chunk, sersic_n=args.sersic_n, keep_stamps=not args.no_stamps,
                         mag_cell=args.mag_cell, z_cell=args.z_cell, galight_cutout=args.galight_cutout,
                         galight_mode=args.galight_mode)
    bars = []

    def progress_factory(total, done):
        if args.no_progress:
            return None
        from tqdm import tqdm

        bars.append(tqdm(total=total, initial=done, unit="galaxy", desc="sizes", dynamic_ncols=True))
        return bars[-1].update

    try:
        summary = run_sizes(config, args.out, workers=args.workers, progress_factory=progress_factory, scheduler=args.scheduler,
                            figures=not args.no_figures)
    finally:
        for bar in bars:
            bar.close()
    head = f"{'z bin':>11} {'N_obj':>6} {'failed':>6} {'sig_meas':>8} {'sig_int':>8} {'(lnR)':>6} {'sig_tot':>8} {'b_kappa':>8}"
    print(f"size noise, measurer {args.measurer}: {summary['n_measured']} galaxies imaged of {summary['n_selected']} selected")
    print(head)
    for b in summary["bins"]:
        print(f"{b['z_lo']:5.2f}-{b['z_hi']:<5.2f} {b['n_obj']:6d} {b['n_failed']:6d} {b['sigma_kappa_measured']:8.4f} "
              f"{b['sigma_kappa_intrinsic']:8.4f} {b['sigma_kappa_intrinsic_lnR']:6.3f} {b['sigma_kappa_total']:8.4f} "
              f"{b['b_kappa_arcsec']:8.4f}")
    print(f"dropped rows: {summary['dropped_rows']}; outside the BGS cut or z range: {summary['failed_bgs_cut_or_z']}; "
          f"cuts applied: {', '.join(summary['cuts_applied'])}")
    print(f"wrote {args.out}/sigma_kappa.json (use: jaxdipole forecast --sigma-kappa {args.out}/sigma_kappa.json)"
          + (f" and {len(summary.get('figures', []))} figures" if summary.get("figures") else ""))
    return 0


def _parse_bins(text):
    try:
        bins = tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"option '--bins' = {text!r}: must be comma-separated integers, e.g. 0,2") from None
    return bins


def _validate(args):
    from jaxdipole.validation.run import ValidationConfig, run_validation
    from jaxdipole.validation.theory import format_validation_table

    base = dict(n_side=32, d_max_mpc_h=60.0, n_realisations=50) if args.quick else {}
    given = {
        "bins": None if args.bins is None else _parse_bins(args.bins),
        "n_side": args.n_side,
        "n_realisations": args.realisations,
        "d_max_mpc_h": args.d_max,
        "chunk": args.chunk,
    }
    base.update({k: v for k, v in given.items() if v is not None})
    if args.preset not in PRESETS:
        raise ConfigError(f"option '--preset' = {args.preset!r}: must be one of {', '.join(PRESETS)}")
    config = ValidationConfig(preset=args.preset, seed=args.seed, counts=args.counts, **base)
    bars = []

    def progress_factory(total, done, label):
        if args.no_progress:
            return None
        from tqdm import tqdm

        bar = tqdm(total=total, initial=done, unit="box", desc=label, dynamic_ncols=True)
        bars.append(bar)
        return bar.update

    try:
        summary = run_validation(config, args.out, progress_factory=progress_factory)
    finally:
        for bar in bars:
            bar.close()
    table = format_validation_table(summary)
    print(table)
    from pathlib import Path

    out = Path(args.out)
    (out / "validation_table.txt").write_text(table + "\n")
    paths = [out / "validation.json", out / "validation_table.txt"]
    if not args.no_figures:
        from jaxdipole.validation.plots import write_validation_figures

        paths += write_validation_figures(out, summary)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _optimise(args):
    from jaxdipole.design.optimise import OptimiseConfig
    from jaxdipole.design.report import format_summary, run_optimise

    if args.grid < 3:
        raise ConfigError(f"option '--grid' = {args.grid}: must be >= 3")
    survey, cosmo = _load_survey(args)
    config = OptimiseConfig(objective=args.objective, f_bin=args.f_bin, probe=args.probe, b_prior_frac=args.b_prior, noise=args.noise,
                            free_lp=args.free_lp, free_edges=args.free_edges, min_width=args.min_width,
                            area_max_deg2=args.area_max, m_max=args.m_max, steps=args.steps,
                            learning_rate=args.lr)
    summary = run_optimise(survey, cosmo, config, args.out, n_grid=args.grid, figures=not args.no_figures)
    print(format_summary(summary))
    print("wrote " + ", ".join(summary["paths"]))
    return 0


def _forecast(args):
    from jaxdipole.dipole.pipeline import forecast
    from jaxdipole.dipole.report import format_table, summary_rows, write_outputs

    if args.shell_width is not None and not args.shell_width > 0:
        raise ConfigError(f"option '--shell-width' = {args.shell_width!r}: must be > 0")
    survey, cosmo = _load_survey(args)
    if args.sigma_kappa:
        from jaxdipole.sizes.run import read_sigma_kappa

        survey = survey.replace(sigma_kappa=tuple(float(x) for x in read_sigma_kappa(args.sigma_kappa, survey.z_edges)))
    table = None
    if args.power == "camb":
        try:
            from jaxdipole.power import camb_power_table

            table = camb_power_table(cosmo)
        except ImportError as exc:
            raise ConfigError(f"option '--power camb': {exc}") from None
    result, numbers, integ = forecast(
        survey, cosmo, noise=args.noise, kappa_shot=args.kappa_shot, power_table=table, shell_width_mpc_h=args.shell_width
    )
    rows = summary_rows(survey, numbers, integ, result)
    print(format_table(rows, float(result.snr_all), args.noise))
    paths = write_outputs(args.out, survey, cosmo, args.noise, rows, result, integ)
    if not args.no_figures:
        from jaxdipole.dipole.plots import write_forecast_figures

        paths += write_forecast_figures(args.out, np.asarray(integ.d_mpc_h), result, survey.z_edges)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "forecast":
            return _forecast(args)
        if args.command == "sizes":
            return _sizes(args)
        if args.command == "fisher":
            return _fisher(args)
        if args.command == "validate":
            return _validate(args)
        if args.command == "optimise":
            return _optimise(args)
    except (ConfigError, ValueError, OSError, ImportError) as exc:
        print(f"jaxdipole: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        # finished chunks are on disk; validate and sizes pick up from them
        print("jaxdipole: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    return 1


if __name__ == "__main__":
    sys.exit(main())
