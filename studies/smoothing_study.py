"""Why the track smoothing cut-off is 15 m: raw vs processed curvature for several cut-offs.

Prints, per track and cut-off wavelength, the peak |curvature| kept and the roughness (RMS of
d(kappa)/ds), and writes a figure of raw vs processed curvature of the thesis course and Monza.

    python studies/smoothing_study.py --out smoothing.png
"""

import argparse

import jax
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from diffveh.driving import centreline
from diffveh.driving import track as T
from diffveh.io import track_io
from diffveh.io.output import save_figure

WAVELENGTHS = [0.0, 5.0, 10.0, 15.0, 25.0, 40.0]


def main():
    jax.config.update("jax_enable_x64", True)
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="smoothing.png")
    args = ap.parse_args()
    print(f"{'track':<13}" + "".join(f"  lc={w:>4.0f}: peak |k|  rough" for w in WAVELENGTHS))
    for name in track_io.shipped_tracks():
        raw = track_io.read_track_csv(track_io.resolve_track(name))
        cells = []
        for lam in WAVELENGTHS:
            cfg = T.TrackConfig(smoothing_wavelength_m=lam)
            trk = centreline.process(
                raw.xy, raw.w_right, raw.w_left, cfg, correct_widths=raw.has_widths
            )
            k = np.asarray(trk.curvature)
            rough = np.sqrt(np.mean((np.diff(k, append=k[:1]) / float(trk.ds)) ** 2))
            cells.append(f"        {np.abs(k).max():8.4f} {rough:7.4f}")
        print(f"{name:<13}" + "".join(cells))

    fig, axes = plt.subplots(2, 2, figsize=(14, 8), constrained_layout=True)
    for row, (name, window) in enumerate([("windsor_f463", (400, 700)), ("Monza", (850, 1100))]):
        raw = track_io.read_track_csv(track_io.resolve_track(name))
        s_raw, k_raw = centreline.raw_curvature(raw.xy)
        for col, xlim in enumerate([None, window]):
            ax = axes[row, col]
            ax.plot(s_raw, k_raw, "o", ms=2.5, color="0.5", label="raw points (3-point circle)")
            for lam in [0.0, 15.0, 40.0]:
                cfg = T.TrackConfig(smoothing_wavelength_m=lam)
                trk = centreline.process(raw.xy, raw.w_right, raw.w_left, cfg)
                ax.plot(trk.s, trk.curvature, lw=0.9, label=f"processed, lambda_c = {lam:g} m")
            if xlim:
                ax.set_xlim(*xlim)
            ax.set_ylim(-0.13, 0.13)
            ax.set_title(name + (" (detail)" if xlim else ""))
            ax.set_xlabel("s [m]")
            ax.set_ylabel("curvature [1/m]")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    print("wrote", save_figure(fig, args.out))


if __name__ == "__main__":
    main()
