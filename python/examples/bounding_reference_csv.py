"""A bounding reference for a 12 kg robot, on a 500 Hz controller clock.

Asks for bounding (gathered, BG) at the requested forward speed in m/s. The
passive gaits of this robot are fast (they scale with the Froude number),
so at a walking speed BG may not exist: gaitd then says where it does, and
this script takes the nearest speed inside those intervals, says so, and
goes on. The CSV has one row per 2 ms tick over whole strides, SI units.

    python examples/bounding_reference_csv.py --speed 2.0 -o bg_500hz.csv
"""

import argparse
import csv
import sys

import gaitd

ROBOT = gaitd.Robot(
    mass_kg=12.0,
    leg_length_m=0.3,
    leg_stiffness_n_per_m=3924.0,
    pitch_inertia_kg_m2=2.16,
    com_from_hind_hip_m=0.15,
    swing_frequency_hz=4.1,
)


def nearest_inside(speed, intervals):
    """The speed in the union of `intervals` nearest to `speed` (a little
    inside an end, where the branch is sampled)."""
    best = None
    for lo, hi in intervals:
        inside = min(max(speed, lo), hi)
        if inside == lo:
            inside = lo + 1e-3 * (hi - lo)
        elif inside == hi:
            inside = hi - 1e-3 * (hi - lo)
        if best is None or abs(inside - speed) < abs(best - speed):
            best = inside
    return best


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, default=2.0, help="forward apex speed [m/s]")
    parser.add_argument("--gait", default="BG")
    parser.add_argument("--rate-hz", type=float, default=500.0)
    parser.add_argument("--strides", type=int, default=2)
    parser.add_argument("-o", "--output", default="bg_500hz.csv")
    args = parser.parse_args()

    speed = args.speed
    try:
        orbit = gaitd.solve(ROBOT, args.gait, speed)[0]
    except gaitd.GaitAbsent as absent:
        speed = nearest_inside(speed, absent.intervals)
        if speed is None:
            sys.exit(f"{args.gait} does not exist for this robot: {absent}")
        print(f"{args.gait} does not exist at {args.speed} m/s ({absent}); using {speed:.3f} m/s", file=sys.stderr)
        orbit = gaitd.solve(ROBOT, args.gait, speed)[0]

    si = orbit.si
    print(f"{orbit.gait} at {si['speed_m_per_s']:.3f} m/s: period {si['period_s']:.4f} s, "
          f"{'stable' if orbit.stable else 'unstable'}, footfalls {'-'.join(orbit.footfalls)}", file=sys.stderr)

    # The exact 500 Hz grid (t = 0, 0.002, ... s), whole strides.
    trajectory = orbit.trajectory(rate_hz=args.rate_hz, strides=args.strides, robot=ROBOT, grid="exact")
    names = list(trajectory.keys())
    with open(args.output, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([f"{n} [{trajectory.units[n]}]" for n in names])
        for row in zip(*(trajectory[n] for n in names)):
            writer.writerow([repr(float(v)) for v in row])
    print(f"wrote {len(trajectory['t'])} rows of {len(names)} columns to {args.output}", file=sys.stderr)


if __name__ == "__main__":
    main()
