#!/usr/bin/env python3
"""The closed loop of `contingency infer` (docs/inference.md, "The closed loop").

For each profile: three sessions recorded by `contingency run --profile P` on the built-in
hardware simulator; `infer` on them; three new sessions from the profile it writes
(OUT/estimate.toml); `infer` again, over the same base profile. Then:

- the two posteriors agree: each parameter's two 90 % intervals overlap (two posteriors of
  one truth fail that one time in fifty; one median outside the other's interval is a
  one-in-four event, no test);
- the second sessions' statistics match the first's: the rewarded leg's movements per 40 s
  in the baseline, the contingency and the extinction, the learning ratio (contingency ÷
  baseline) and the contingency's peak quantiles (25, 50, 75, 90 %), each difference's 95 %
  interval from 2000 bootstrap resamples (each phase's count Poisson about the one seen,
  its peaks drawn with replacement) holding 0.

A record or posterior already in --out is read again rather than made anew.

Usage: python3 benches/closed_loop.py [--bin target/release/contingency] [--out DIR]
       [--speed 20] [--profiles U05,U07]
Prints a table per profile and the verdict; exits 1 if any check fails.
"""

import argparse
import csv
import json
import random
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENGAGEMENT = "\n[engagement]\nvigour_gain = 1.0\nrate_gain = 1.0\npatience = 30\n"


def record(binary, profile, out, seeds, speed):
    """Records one session per seed, at once (a record already there is kept: `--out` of an
    earlier run is read again); the record directories."""
    runs = []
    for seed in seeds:
        dest = out / f"session-{seed}"
        if (dest / "session.toml").exists():
            runs.append((dest, None))
            continue
        cmd = [binary, "run", "--quiet", "--speed", str(speed), "--seed", str(seed),
               "--profile", str(profile), "--out", str(dest)]
        runs.append((dest, subprocess.Popen(cmd, stdout=subprocess.DEVNULL)))
    for dest, child in runs:
        if child is not None and child.wait() not in (0, 3):
            sys.exit(f"{dest}: run failed")
    return [dest for dest, _ in runs]


def infer(binary, sessions, base, out):
    if (out / "infer.json").exists():
        return json.loads((out / "infer.json").read_text())
    cmd = [binary, "infer", *map(str, sessions), "--profile", str(base),
           "--out", str(out), "--json"]
    return json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)


def movements(session):
    """The rewarded leg's movements: (phase, peak) per row."""
    with open(session / "movements.csv") as f:
        rows = list(csv.DictReader(f))
    leg = None
    with open(session / "session.toml") as f:
        for line in f:
            if line.startswith("target_sensor") and leg is None:
                leg = line.split("=")[1].strip().strip('"')
    return [(r["phase"], float(r["peak_mps2"])) for r in rows if r["sensor"] == leg]


def phase_segments(session):
    """Each phase's length in 40 s segments, from the record's config."""
    text = (session / "session.toml").read_text()
    value = lambda key: float(text.split(f"\n{key} = ")[1].split("\n")[0])
    return {
        "baseline": value("baseline_s") / 40.0,
        "contingency": value("segments") * value("segment_s") / 40.0,
        "extinction": value("extinction_s") / 40.0,
    }


def statistics(sessions_movements, segments):
    """The statistics of a set of sessions (each a list of (phase, peak))."""
    counts = {p: sum(sum(1 for m in s if m[0] == p) for s in sessions_movements)
              for p in segments}
    n = len(sessions_movements)
    rate = {p: counts[p] / (segments[p] * n) for p in segments}
    peaks = sorted(m[1] for s in sessions_movements for m in s if m[0] == "contingency")
    q = lambda p: peaks[min(len(peaks) - 1, int(p * len(peaks)))] if peaks else float("nan")
    out = {f"{p}_rate": rate[p] for p in segments}
    out["learning_ratio"] = rate["contingency"] / rate["baseline"] if rate["baseline"] else float("nan")
    for p in (0.25, 0.5, 0.75, 0.9):
        out[f"peak_q{int(p * 100)}"] = q(p)
    return out


def resample(sessions_movements, rng):
    """A parametric bootstrap resample: each session's count in each phase drawn as a
    Poisson variable about the count seen (normal, for counts of tens), its movements drawn
    with replacement from the phase's."""
    out = []
    for s in sessions_movements:
        by_phase = {}
        for m in s:
            by_phase.setdefault(m[0], []).append(m)
        drawn = []
        for ms in by_phase.values():
            n = max(0, round(rng.gauss(len(ms), len(ms) ** 0.5)))
            drawn.extend(rng.choice(ms) for _ in range(n))
        out.append(drawn)
    return out


def compare(first, second, segments, rng):
    a, b = statistics(first, segments), statistics(second, segments)
    diffs = {k: [] for k in a}
    for _ in range(2000):
        ra, rb = statistics(resample(first, rng), segments), statistics(resample(second, rng), segments)
        for k in a:
            diffs[k].append(rb[k] - ra[k])
    rows = []
    for k in a:
        d = sorted(diffs[k])
        lo, hi = d[int(0.025 * len(d))], d[int(0.975 * len(d)) - 1]
        rows.append((k, a[k], b[k], lo, hi, lo <= 0.0 <= hi))
    return rows


def loop(binary, name, out, speed, rng):
    out.mkdir(parents=True, exist_ok=True)
    base = ROOT / "fixtures" / "infants" / f"{name}.toml"
    truth = out / f"{name}-truth.toml"
    truth.write_text(base.read_text() + ENGAGEMENT)
    first = record(binary, truth, out / "first", [1, 2, 3], speed)
    post_a = infer(binary, first, base, out / "infer-first")
    estimate = out / "infer-first" / "estimate.toml"
    second = record(binary, estimate, out / "second", [11, 12, 13], speed)
    post_b = infer(binary, second, base, out / "infer-second")
    ok = True
    print(f"\n{name}: posteriors (median [90 %]) from the first and the second sessions")
    print("| parameter | first | second | intervals overlap |\n|---|---|---|---|")
    for p, a in post_a["parameters"].items():
        b = post_b["parameters"][p]
        agree = a["ci90"][0] <= b["ci90"][1] and b["ci90"][0] <= a["ci90"][1]
        ok &= agree
        fmt = lambda e: f"{e['median']:.3g} [{e['ci90'][0]:.3g}, {e['ci90'][1]:.3g}]"
        print(f"| {p} | {fmt(a)} | {fmt(b)} | {'yes' if agree else 'NO'} |")
    segments = phase_segments(first[0])
    rows = compare([movements(s) for s in first], [movements(s) for s in second], segments, rng)
    print(f"\n{name}: the sessions' statistics, first and second (difference's 95 % interval)")
    print("| statistic | first | second | second − first, 95 % | holds 0 |\n|---|---|---|---|---|")
    for k, a, b, lo, hi, holds in rows:
        ok &= holds
        print(f"| {k} | {a:.3g} | {b:.3g} | [{lo:+.3g}, {hi:+.3g}] | {'yes' if holds else 'NO'} |")
    return ok


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bin", default=str(ROOT / "target" / "release" / "contingency"))
    parser.add_argument("--out", default=str(ROOT / "target" / "closed-loop"))
    parser.add_argument("--speed", default="20")
    parser.add_argument("--profiles", default="U05,U07")
    args = parser.parse_args()
    rng = random.Random(43)
    ok = all([loop(args.bin, name, Path(args.out) / name, args.speed, rng)
              for name in args.profiles.split(",")])
    print("\nclosed loop:", "every check holds" if ok else "a check FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
