"""The measurement noise of each built-in imaging description, the table ``jaxdipole compare``
reads (data/imaging_sigma_kappa.json): for every description, the command

    jaxdipole sizes --imaging NAME --n-galaxies N --seed 0 --no-stamps --no-figures --out DIR/NAME

(the built-in BGS-like mock, jaxfit measurer, the same galaxies and noise seeds for every
description) and, per redshift bin, the sigma_kappa,measured it printed.

    python -m jaxdipole.data.make_imaging_noise [--n-galaxies 1500] [--work DIR]

Runs resume (each is a ``jaxdipole sizes`` folder under DIR); the table is rewritten at the end.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from importlib import resources
from pathlib import Path

from jaxdipole.sizes.imaging.descriptions import IMAGING

TABLE = "data/imaging_sigma_kappa.json"


def command(name: str, n_galaxies: int, out: str) -> list[str]:
    return [
        "sizes",
        "--imaging",
        name,
        "--n-galaxies",
        str(n_galaxies),
        "--seed",
        "0",
        "--no-stamps",
        "--no-figures",
        "--no-progress",
        "--out",
        out,
    ]


WHAT = (
    "sigma_kappa,measured per redshift bin of each imaging description: the rms of "
    "(R_measured - R_true) / R_true of the built-in BGS-like mock's galaxies (r < 19.5) in that "
    "description's simulated coadd, measured by the jaxfit Sersic fit"
)


def sizes_config(name: str, n_galaxies: int):
    """The SizesConfig of :func:`command` (the CLI's defaults for everything else;
    tests/sizes/test_imaging_noise_table.py holds the two equal)."""
    from jaxdipole.sizes.run import SizesConfig

    return SizesConfig(imaging=name, n_galaxies=n_galaxies, seed=0, keep_stamps=False)


def work_name(imaging: str) -> str:
    """The folder under ``work`` of one description's run: a built-in's name, or for a file
    its stem and a digest of its absolute path (an absolute or nested path joined to the
    work folder would name the file itself or a folder elsewhere; two files of one stem in
    different folders would share a run)."""
    if imaging in IMAGING:
        return imaging
    where = str(Path(imaging).expanduser().resolve())
    return f"{Path(imaging).stem}-{hashlib.sha256(where.encode()).hexdigest()[:10]}"


def measure_table(names, n_galaxies: int, work) -> dict:
    """{name: row} for the imaging descriptions ``names``: each the run of ``jaxdipole
    sizes`` that :func:`command` records, in ``work/NAME`` (resumed if there), and the
    sigma_kappa,measured it found per bin."""
    from jaxdipole.sizes.run import run_sizes

    table = {}
    for name in names:
        out = str(Path(work) / work_name(name))
        cmd = command(name, n_galaxies, out)
        summary = run_sizes(sizes_config(name, n_galaxies), out)
        table[name] = {
            "command": "jaxdipole " + " ".join(c for c in cmd if c != "--no-progress"),
            "z_edges": summary["z_edges"],
            "n_measured_per_bin": [b["n_obj"] for b in summary["bins"]],
            "sigma_kappa_measured": [b["sigma_kappa_measured"] for b in summary["bins"]],
            "imaging_numbers": summary["config"]["imaging"]["numbers"],
        }
    return table


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--n-galaxies", type=int, default=1500)
    p.add_argument("--work", default="imaging_noise_runs")
    p.add_argument("--only", nargs="*", default=list(IMAGING))
    args = p.parse_args(argv)
    path = Path(str(resources.files("jaxdipole").joinpath(TABLE)))
    table = json.loads(path.read_text()) if path.exists() else {"imaging": {}}
    table["imaging"].update(measure_table(args.only, args.n_galaxies, args.work))
    table["what"] = WHAT
    table["made_by"] = f"python -m jaxdipole.data.make_imaging_noise --n-galaxies {args.n_galaxies}"
    path.write_text(json.dumps(table, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
