"""``jaxdipole convert``: a survey's own files to the package's catalogues (docs/formats.md)."""

from __future__ import annotations

from jaxdipole.errors import ConfigError


def add_parser(sub) -> None:
    m = sub.add_parser(
        "convert",
        help="DESI LSS catalogues, Legacy Surveys photometry and LSST Object tables to "
        "measure's and kappa's catalogues",
        description="desi-lss: DESI LSS clustering catalogues (data or randoms; the caps as "
        "several files) to a number-count or random catalogue of jaxdipole measure. "
        "desi-legacy: DESI's clustering catalogue joined by TARGETID with Legacy Surveys "
        "Tractor or sweep files to the galaxy catalogue of jaxdipole kappa (extinction-"
        "corrected AB magnitudes, the circularised half-light radius). desi-lsst: the same from "
        "LSST Object tables, each target matched to its nearest object on the sky. Writes the table "
        "(.fits or .csv) and, beside it, NAME.json: the options, the inputs' SHA-256 and the "
        "rows dropped by reason (docs/formats.md).",
    )
    m.add_argument(
        "--from", dest="conversion", required=True, choices=("desi-lss", "desi-legacy", "desi-lsst"),
        help="the conversion",
    )  # fmt: skip
    m.add_argument("--out", required=True, help="the table to write (.fits or .csv)")
    m.add_argument(
        "--files", nargs="+", default=None, metavar="FITS",
        help="desi-lss: the LSS clustering catalogues (e.g. BGS_BRIGHT_NGC_clustering.dat.fits "
        "BGS_BRIGHT_SGC_clustering.dat.fits, or the random files)",
    )  # fmt: skip
    m.add_argument(
        "--weighting", default="fkp", choices=("fkp", "completeness", "none"),
        help="desi-lss: the weight per object: fkp = WEIGHT x WEIGHT_FKP (default), "
        "completeness = WEIGHT, none = 1",
    )  # fmt: skip
    m.add_argument(
        "--fkp-p0", type=float, default=None, metavar="P0",
        help="desi-lss: compute WEIGHT_FKP = 1 / (1 + NX P0) from NX, P0 in (Mpc/h)^3 (default: "
        "the files' WEIGHT_FKP column); the same P0 for the data and their randoms",
    )  # fmt: skip
    m.add_argument(
        "--clustering", nargs="+", default=None, metavar="FITS",
        help="desi-legacy, desi-lsst: the DESI clustering catalogues (TARGETID, RA, DEC, Z)",
    )  # fmt: skip
    m.add_argument(
        "--photometry", nargs="+", default=None, metavar="FITS",
        help="desi-legacy: Legacy Surveys DR9 Tractor or sweep files",
    )  # fmt: skip
    m.add_argument(
        "--radius", default="circularised", choices=("circularised", "major"),
        help="desi-legacy: the half-light radius: circularised SHAPE_R sqrt((1-e)/(1+e)) "
        "(default, the size stage's convention) or major (SHAPE_R)",
    )  # fmt: skip
    m.add_argument(
        "--maskbits", default="1,12,13", metavar="BITS",
        help="desi-legacy: MASKBITS bits that reject an object (default 1,12,13: BRIGHT, "
        "GALAXY, CLUSTER, as DESI's BGS targeting; none: no bit)",
    )  # fmt: skip
    m.add_argument(
        "--fracmasked-max", type=float, default=0.4,
        help="desi-legacy: largest FRACMASKED in any band (default 0.4)",
    )  # fmt: skip
    m.add_argument(
        "--fracflux-max", type=float, default=5.0,
        help="desi-legacy: largest FRACFLUX in any band, the blending cut (default 5)",
    )  # fmt: skip

    m.add_argument(
        "--objects", nargs="+", default=None, metavar="FILE",
        help="desi-lsst: LSST Object tables (FITS or Parquet; objectId, coord_ra, coord_dec, "
        "{b}_cModelFlux, the size band's moments and PSF moments, refExtendedness, ebv)",
    )  # fmt: skip
    m.add_argument(
        "--extinction", default=None, metavar="g=R,r=R,z=R|none",
        help="desi-lsst (required): A_b / E(B-V) per band for the magnitudes' Galactic "
        "extinction with the table's ebv, or none for magnitudes not corrected",
    )  # fmt: skip
    m.add_argument(
        "--match-arcsec", type=float, default=1.0,
        help="desi-lsst: largest separation of a DESI target and its LSST object (default 1)",
    )  # fmt: skip
    m.add_argument(
        "--size-band", default="r", choices=("g", "r", "i", "z"),
        help="desi-lsst: the band whose adaptive moments give the size (default r)",
    )  # fmt: skip
    m.add_argument(
        "--pixel-arcsec", type=float, default=0.2,
        help="desi-lsst: the moments' pixel in arcsec (default 0.2, LSSTCam's)",
    )  # fmt: skip


def _extinction(text):
    if text is None:
        raise ConfigError(
            "'extinction' is needed with 'conversion' = 'desi-lsst': A_b / E(B-V) per band "
            "(g=R,r=R,z=R) or none; the package ships no coefficients for LSST's filters",
            fields=("extinction",),
        )
    if text.strip().lower() == "none":
        return None
    try:
        pairs = [p.split("=") for p in text.split(",")]
        return {k.strip(): float(v) for k, v in pairs}
    except ValueError:
        raise ConfigError(
            f"'extinction' = {text!r}: g=R,r=R,z=R (A_b / E(B-V) per band) or none",
            fields=("extinction",),
        ) from None


def _bits(text: str) -> tuple[int, ...]:
    if text.strip().lower() == "none":
        return ()
    try:
        return tuple(int(b) for b in text.split(",") if b.strip())
    except ValueError:
        raise ConfigError(
            f"'maskbits' = {text!r}: comma-separated bit numbers (e.g. 1,12,13) or none",
            fields=("maskbits",),
        ) from None


def run(args) -> int:
    from jaxdipole.formats import (
        LegacyCuts,
        convert_desi_legacy,
        convert_desi_lss,
        convert_desi_lsst,
    )

    used = {
        "desi-lss": ("files",),
        "desi-legacy": ("clustering", "photometry"),
        "desi-lsst": ("clustering", "objects"),
    }[args.conversion]
    for name in ("files", "clustering", "photometry", "objects"):
        given = getattr(args, name) is not None
        if given != (name in used):
            raise ConfigError(
                f"'{name}' {'is needed' if not given else 'is not read'} with 'conversion' = "
                f"{args.conversion!r}",
                fields=(name,),
            )
    # an option of the other conversion, set, would be ignored: refused instead
    legacy = {"radius": "circularised", "maskbits": "1,12,13", "fracmasked_max": 0.4,
              "fracflux_max": 5.0}  # fmt: skip
    lss = {"weighting": "fkp", "fkp_p0": None}
    lsst = {"extinction": None, "match_arcsec": 1.0, "size_band": "r", "pixel_arcsec": 0.2}
    others = {
        "desi-lss": {**legacy, **lsst},
        "desi-legacy": {**lss, **lsst},
        "desi-lsst": {**lss, **legacy},
    }[args.conversion]
    for name, default in others.items():
        if getattr(args, name) != default:
            raise ConfigError(
                f"'{name}' is not read with 'conversion' = {args.conversion!r}", fields=(name,)
            )
    if args.conversion == "desi-lss":
        info = convert_desi_lss(args.files, args.out, args.weighting, args.fkp_p0)
    elif args.conversion == "desi-lsst":
        info = convert_desi_lsst(
            args.clustering,
            args.objects,
            args.out,
            _extinction(args.extinction),
            args.match_arcsec,
            args.size_band,
            args.pixel_arcsec,
        )
    else:
        cuts = LegacyCuts(
            maskbits=_bits(args.maskbits),
            fracmasked_max=args.fracmasked_max,
            fracflux_max=args.fracflux_max,
        )
        info = convert_desi_legacy(args.clustering, args.photometry, args.out, cuts, args.radius)
    for why, n in info["dropped"].items():
        if n:
            print(f"  dropped {n}: {why}")
    print(f"wrote {info['rows']} rows to {info['table']} (record: {info['table']}.json)")
    return 0
