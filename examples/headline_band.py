"""The headline S/N as a band over plausible galaxy populations (docs/results.md, "The headline").

    python examples/headline_band.py [--area 300] [--seed 3] [--workdir DIR]

The kappa noise per galaxy depends on the population the survey observes, not only on the
estimator. For each population the package holds (the built-in mock; the independent
mock's variants, galaxies/independent.py), `jaxdipole kappa` runs the default learned
estimator on its flux-limited r < 19.5 sample over ``--area`` deg^2 and its
sigma_kappa,effective per bin, sqrt(scatter^2 + measured^2) / |response| with the preset's
LSST Y1 measurement noise (the preset's own formula, data/make_kappa_noise.py), replaces the
default preset's; the survey (counts, bias, area, shells) stays the same. The
true-model bound of each population (its exact score's 1/sqrt(<s^2>)) gives the best any
estimator could do there. The band holds the headline itself, the preset's own draw of the
package mock (2,000 deg^2, seed 11), beside the 300 deg^2 one, which differs from it by the
draws' noise. ~6 min on the 2 cores; a rerun with the same ``--workdir``
resumes each `jaxdipole kappa` run.
"""

import argparse
import tempfile
from pathlib import Path

import jax
import numpy as np

jax.config.update("jax_enable_x64", True)

import jaxdipole as jd
from jaxdipole.data.make_kappa_noise import total_sigma_kappa
from jaxdipole.galaxies import (
    VARIANTS,
    bgs_mock,
    independent_mock,
    true_scores,
)
from jaxdipole.sizes import (
    KappaConfig,
    bin_means,
    information_per_bin,
    run_kappa,
    selected_mask,
)


def _snr(preset, sigma, cosmo):
    fc = jd.forecast(preset.replace(sigma_kappa=tuple(float(s) for s in sigma)), cosmo)
    return np.asarray(fc.snr_bins), float(fc.snr_all)


def main(area=300.0, seed=3, workdir=None):
    cosmo = jd.PLANCK18_PAPER
    workdir = Path(workdir or tempfile.mkdtemp(prefix="headline_band_"))
    preset = jd.load_preset("desi-bgs-lsst-y1", cosmo)
    z_edges = np.asarray(preset.z_edges)
    measured = np.asarray(preset.sigma_kappa_measured)
    pops = [("package mock", lambda: bgs_mock(seed=seed, area_deg2=area), None)] + [
        (v, lambda v=v: independent_mock(v, seed=seed, area_deg2=area, r_max=19.5), v)
        for v in VARIANTS
    ]
    rows = []
    for name, draw, variant in pops:
        cat = draw()
        config = KappaConfig(
            catalogue=f"{name}, seed {seed}, {area:g} deg^2",
            estimator="learned",
            z_edges=tuple(z_edges),
            seed=seed,
        )
        out = workdir / name.replace(" ", "-")
        s = run_kappa(config, out, catalogue=cat)
        scatter = np.array([b["scatter"] for b in s["bins"]], dtype=float)
        response = np.array([b["response"] for b in s["bins"]], dtype=float)
        learned = total_sigma_kappa(scatter, response, measured)
        base = cat.take(selected_mask(cat, z_edges))
        if variant is None:
            from jaxdipole.galaxies import load_mock_params
            from jaxdipole.galaxies import selection as sel

            f = np.asarray(
                information_per_bin(sel.model_arrays(load_mock_params()), cosmo, z_edges, 19.5)[0]
            )
        else:
            f, _, _ = bin_means(true_scores(variant, base) ** 2, base.z, z_edges)
        bound = total_sigma_kappa(1.0 / np.sqrt(np.asarray(f)), 1.0, measured)
        rows.append(
            (name, learned, _snr(preset, learned, cosmo), bound, _snr(preset, bound, cosmo))
        )
    print(f"\n{area:g} deg^2 per population, seed {seed}; the survey is the default preset's")
    print(
        "population            sigma_eff learned (per bin)    S/N learned   bound sigma_eff              S/N bound"
    )
    for name, learned, (_, snr_l), bound, (_, snr_b) in rows:
        print(
            f"{name:20s}  {', '.join(f'{x:.3f}' for x in learned)}   {snr_l:6.2f}     "
            f"{', '.join(f'{x:.3f}' for x in bound)}   {snr_b:6.2f}"
        )
    # the headline itself: the preset's sigma_kappa, made the same way on another draw of
    # the package mock (2,000 deg^2, seed 11: data/make_kappa_noise.py), so the band holds it
    headline = _snr(preset, preset.sigma_kappa, cosmo)[1]
    print(
        f"default preset (its shipped sigma_kappa: the package mock, 2,000 deg^2, seed 11)"
        f"   {headline:6.2f}"
    )
    lo = min([r[2][1] for r in rows] + [headline])
    hi = max([r[2][1] for r in rows] + [headline])
    print(f"headline band (learned estimator): {lo:.2f} - {hi:.2f}")
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--area", type=float, default=300.0)
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--workdir", default=None)
    a = ap.parse_args()
    main(a.area, a.seed, a.workdir)
