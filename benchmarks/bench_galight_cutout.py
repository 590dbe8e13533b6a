"""galight's cost against the fraction of the stamp it fits (`--galight-cutout`) and its
mode (`--galight-mode`).

    python benchmarks/bench_galight_cutout.py

One m_r = 18.5 galaxy at R = 0.8 and 1.6 arcsec (101 and 201 px stamps), fitted in mode
'paper' on the whole stamp (cutout 1) and on the central half (0.5, the default), and in
mode 'polished' (the default) on the central half: wall time of one fit each and the
fitted R. Needs `pip install -e '.[galight]'`.
"""

import time

from jaxdipole.sizes.imaging.stamps import make_imaging, simulate_stamp
from jaxdipole.sizes.measurers.methods import measure_galight


def main():
    imaging = make_imaging()
    print(f"{'R_true':>6} {'stamp':>5} {'cutout':>6} {'mode':>8} {'R_fit':>8} {'time':>7}")
    for r in (0.8, 1.6):
        st = simulate_stamp(r, 18.5, 1, imaging)
        for frac, mode in ((1.0, "paper"), (0.5, "paper"), (0.5, "polished")):
            t0 = time.perf_counter()
            res = measure_galight(st.image, st.rms, imaging, cutout_frac=frac, mode=mode)
            print(
                f"{r:6.2f} {st.image.shape[0]:5d} {frac:6.2f} {mode:>8} {res.r_half_arcsec:8.4f} "
                f"{time.perf_counter() - t0:6.1f}s"
            )


if __name__ == "__main__":
    main()
