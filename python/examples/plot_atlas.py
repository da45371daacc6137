"""The bifurcation diagram of a model and the footfall diagram of one of its
orbits, drawn with matplotlib (an optional dependency) into one PNG.

    python examples/plot_atlas.py --lb 0.5 --gait BG --speed 5 -o atlas.png
"""

import argparse

import gaitd

COLOURS = {"PF": "#000000", "BG": "#E69F00", "BE": "#56B4E9", "HG": "#009E73", "HE": "#A08C00",
           "FG": "#0072B2", "FE": "#D55E00", "GG": "#CC79A7", "GE": "#6A3D9A"}
LEGS = ["BL", "FL", "BR", "FR"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lb", type=float, default=0.5, help="COM from the hind hip over torso length")
    parser.add_argument("--gait", default="BG")
    parser.add_argument("--speed", type=float, default=5.0, help="apex speed (model units)")
    parser.add_argument("-o", "--output", default="atlas.png")
    args = parser.parse_args()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    model = gaitd.Model(lb=args.lb)
    atlas = gaitd.atlas(model)
    fig, (diagram, footfall) = plt.subplots(2, 1, figsize=(8, 8), gridspec_kw={"height_ratios": [3, 1]})

    # Apex speed against dphi at the apex, one curve per branch, coloured by
    # gait, unstable parts dashed (as in the paper's figure).
    # One line per run of orbits of the same gait and stability (a run ends
    # on the first orbit of the next, so the curve stays connected).
    for branch in atlas.branches:
        orbits = branch.orbits
        start = 0
        for i in range(1, len(orbits) + 1):
            first = orbits[start]
            if i < len(orbits) and (orbits[i].gait, orbits[i].stable) == (first.gait, first.stable):
                continue
            run = orbits[start:i + 1]
            diagram.plot([o.speed for o in run], [o.dphi for o in run], color=COLOURS[first.gait],
                         linestyle="-" if first.stable else "--", linewidth=1.5)
            start = i
    for point in atlas.bifurcations:
        diagram.plot(point.speed, point.vector[4], "kD", markersize=5)
        diagram.annotate(point.label, (point.speed, point.vector[4]), xytext=(4, 4), textcoords="offset points")
    for gait, colour in COLOURS.items():
        diagram.plot([], [], color=colour, label=gait)
    diagram.legend(ncol=5, fontsize=8)
    diagram.set_xlabel("apex speed [sqrt(g l0)]")
    diagram.set_ylabel("dphi at apex")
    diagram.set_title(f"atlas of lb = {args.lb}: {len(atlas.branches)} branches")

    # Footfalls of the chosen orbit over two strides: stance bars per leg.
    orbit = atlas.solve(args.gait, args.speed)[0]
    v = orbit.vector
    period = v[21]
    for row, leg in enumerate(LEGS):
        touchdown, liftoff = v[13 + 2 * row] % period, v[14 + 2 * row] % period
        duty = ((liftoff - touchdown) % period) / period
        for stride in range(-1, 2):
            start = touchdown + stride * period
            bars = [(max(start, 0.0), min(start + duty * period, 2 * period))]
            for lo, hi in bars:
                if hi > lo:
                    footfall.broken_barh([(lo / period, (hi - lo) / period)], (row - 0.4, 0.8),
                                         color="black" if leg.endswith("L") else "grey")
        footfall.text(2.02, row, f"duty {duty:.2f}", va="center", fontsize=8)
    footfall.set_yticks(range(4), LEGS)
    footfall.set_xlim(0, 2)
    footfall.invert_yaxis()
    footfall.set_xlabel("time [strides]")
    footfall.set_title(f"{orbit.gait} at apex speed {orbit.speed:.3f}")
    fig.tight_layout()
    fig.savefig(args.output, dpi=100)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
