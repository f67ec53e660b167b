"""The HD patch analysis over a revolution (the thesis' Fig. 5.7): per patch the load the
standard model put on it and the share of it the refined film carries, over the shaft angle.

    cargo run --release -p pistongap --example hd_patches -- hd_patches.csv 35 25 2 10 deformed
    python plot_patches.py hd_patches.csv [--out hd_patches.png]
"""

import argparse
from pathlib import Path

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv")
    ap.add_argument("--out")
    args = ap.parse_args(argv)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    d = np.genfromtxt(args.csv, delimiter=",", names=True)
    d = np.atleast_1d(d)
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].semilogy(d["shaft_angle_deg"], d["required_N"], "o", label="required (standard model)")
    ax[0].semilogy(d["shaft_angle_deg"], d["carried_N"], "x", label="carried (refined film)")
    ax[0].set_ylabel("load on the patch [N]")
    ax[0].legend()
    ax[1].bar(d["shaft_angle_deg"], 100 * d["share"], width=4)
    ax[1].set_ylabel("supported [%]")
    ax[1].set_ylim(0, 105)
    ax[1].set_xlabel("shaft angle [deg]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle("HD patch analysis: load the refined film carries")
    fig.tight_layout()
    out = Path(args.out or Path(args.csv).with_suffix(".png"))
    fig.savefig(out, dpi=110)
    print(f"{len(d)} patches, {int(np.sum(d['share'] >= 1))} fully supported; wrote {out}")


if __name__ == "__main__":
    main()
