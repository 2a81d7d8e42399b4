#!/usr/bin/env python3
"""Period of the free vibration in a history.csv after a given time.

Usage: free_vibration_period.py HISTORY.csv COLUMN T_START
Prints the mean period between successive upward zero crossings of
(column - its mean after T_START), with linear interpolation of each crossing,
and the peak |column| over the whole run.
"""
import csv
import sys


def main():
    path, col, t0 = sys.argv[1], sys.argv[2], float(sys.argv[3])
    with open(path) as f:
        rows = list(csv.DictReader(f))
    t = [float(r["t"]) for r in rows]
    y = [float(r[col]) for r in rows]
    tail = [(ti, yi) for ti, yi in zip(t, y) if ti >= t0]
    mean = sum(yi for _, yi in tail) / len(tail)
    ups = []
    for (ta, ya), (tb, yb) in zip(tail, tail[1:]):
        a, b = ya - mean, yb - mean
        if a < 0 <= b:
            ups.append(ta + (tb - ta) * (-a) / (b - a))
    periods = [b - a for a, b in zip(ups, ups[1:])]
    if not periods:
        sys.exit("no full period after t_start")
    T = sum(periods) / len(periods)
    amp = max(abs(yi - mean) for _, yi in tail)
    print(f"peak |{col}| = {max(abs(v) for v in y):.6e} m; after t = {t0} s: "
          f"{len(periods)} periods, mean T = {T:.6f} s (omega = {6.283185307179586 / T:.4f} rad/s), "
          f"amplitude {amp:.6e} m, mean {mean:.3e} m")


if __name__ == "__main__":
    main()
