#!/usr/bin/env python3
"""Fit the main job's demonstrations from Python and draw each component's stiffness.

After the main job (`cargo run --release -- run pipelines/assembly.ron`) and `pip install
./python`:

    python3 examples/python/fit_assembly.py out/assembly/demos --plot stiffness.png

It fits the 5-component TP-GMM the main job fits (its demonstration topics, 100 Hz,
8 restarts), estimates each component's stiffness with the built-in WLS + Higham and with
the same estimator written here in NumPy, prints both traces and their largest difference,
and, where matplotlib is installed, draws each component's stiffness ellipsoid (the
eigenvectors scaled by the eigenvalues) to the PNG named by --plot.
"""

import argparse
import glob
import os
import sys

import numpy as np

import supple


def wls_higham(data):
    """Rozo et al. 2013, Eq. (5) by weighted least squares, then Eq. (6), the nearest
    symmetric positive semi-definite matrix: F_n ≈ KP (µ̂x_n − x_n), weights h_n."""
    h = data.weights[:, None]
    dd = (h * data.offsets).T @ data.offsets
    k = np.linalg.solve(dd, (h * data.offsets).T @ data.forces).T
    sym = (k + k.T) / 2
    w, v = np.linalg.eigh(sym)
    return v @ np.diag(np.clip(w, 0, None)) @ v.T


def plot(stiffness, path):
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no plot (pip install matplotlib)")
        return
    u, v = np.mgrid[0 : 2 * np.pi : 40j, 0 : np.pi : 20j]
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    fig = plt.figure(figsize=(3 * len(stiffness), 3.6))
    top = max(np.linalg.eigvalsh(k).max() for k in stiffness)
    for i, k in enumerate(stiffness):
        w, vecs = np.linalg.eigh(k)
        e = np.einsum("ij,j,jkl->ikl", vecs, np.clip(w, 0, None), sphere)
        ax = fig.add_subplot(1, len(stiffness), i + 1, projection="3d")
        ax.plot_surface(*e, color="goldenrod", alpha=0.8, linewidth=0)
        ax.set(xlim=(-top, top), ylim=(-top, top), zlim=(-top, top), title=f"component {i}\ntrace {np.trace(k):.0f} N/m")
        ax.set_axis_off()
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    fig.savefig(path, dpi=120)
    print(f"stiffness ellipsoids drawn to {path}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("demos", help="the main job's demos/ folder (or any folder of demo.mcap files)")
    ap.add_argument("--plot", help="a PNG to draw the stiffness ellipsoids into")
    a = ap.parse_args()
    files = sorted(glob.glob(os.path.join(a.demos, "*", "demo.mcap")))
    if not files:
        sys.exit(f"{a.demos}: no */demo.mcap (run the main job first)")
    options = dict(frame_topics=["/scene/leg"], wrench_topic="/load/spring", sample_hz=100.0, max_frame_age=0.1, restarts=8, seed=1)
    builtin = supple.fit(files, 5, estimator="wls-higham", **options)
    ours = supple.fit(files, 5, estimator=wls_higham, **options)
    s = builtin.summary
    print(f"{s['demos']} demonstrations, {s['points']} points, K = {s['components']}, {s['iterations']} EM iterations")
    for i, (kb, ko) in enumerate(zip(builtin.stiffness, ours.stiffness)):
        print(f"component {i}: trace {np.trace(kb):8.1f} N/m (built-in)  {np.trace(ko):8.1f} N/m (NumPy)")
    print(f"largest difference: {np.abs(builtin.stiffness - ours.stiffness).max():.2e} N/m")
    if a.plot:
        plot(builtin.stiffness, a.plot)


if __name__ == "__main__":
    main()
