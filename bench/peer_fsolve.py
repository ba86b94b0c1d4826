#!/usr/bin/env python3
"""Benchmark peer: SciPy's fsolve on the paper's forward equations, against the shieldpose CLI.

What this is
    The paper (Sec. 1.2 of /work/shared/seed/column-length-attitude-paper.md) solves its 8-equation
    forward system with MATLAB's fsolve. This script is the open equivalent: the same 8 equations
    (the listing's constants verbatim) solved with ``scipy.optimize.fsolve`` (MINPACK hybrd, finite-
    difference Jacobian, as the listing gives none), timed per solve, and compared in one run with
    the Rust solver behind ``target/release/shieldpose``. It shares no code with the Rust solver.

How to run (from anywhere; paths are relative to the repository)
    python3 bench/peer_fsolve.py --build          # cargo build --release -p shieldpose-tools first
    python3 bench/peer_fsolve.py                  # use an existing target/release/shieldpose
    python3 bench/peer_fsolve.py --shieldpose PATH --repeat 50
    python3 bench/peer_fsolve.py --peer-only      # fsolve half only, no Rust binary needed
    Needs numpy and scipy (``pip install scipy numpy``) and mpmath.

Inputs (written to a temporary directory, header ``front_mm,rear_mm``, shown with --keep-inputs)
    * trajectory.csv: 2000 rows, S1 and S2 moving smoothly from 2100/2100 mm down to 1600/1600 and
      back (about 0.5 mm per row, the two columns differing by up to 40 mm, pitch within +-2 deg).
    * random.csv: the converged forward rows of kinematics/tests/data/reference_random.csv (Table 1
      plus random poses over the column stroke, |pitch| <= 15 deg).

What it measures
    * fsolve cold: every random.csv row from the listing's fixed guess, extended to 8 entries,
      (1, 1, 1, 3, 3, 3, 1.4, 1.4). Failures are counted: ``diverged`` when fsolve reports no
      convergence (ier != 1) or leaves a residual above 1e-3, ``other`` when it converges to a
      different real solution of the equations than the reference pose (another assembly of the
      mechanism, e.g. with a negative height). It diverges at S1 = S2 = 1600.
    * fsolve warm: trajectory.csv in order, each row seeded from fsolve's solution of the previous
      row (the first from the cold guess): the fair peer of the Rust warm solve.
    * Time per solve with time.perf_counter_ns after a warm-up of 50 solves; median and p99 over
      all solves of --passes passes (default 3) over the inputs.
    * shieldpose: ``bench --input F --repeat N --json`` on trajectory.csv (warm figure) and on
      random.csv (cold figure), plus its inverse figure; ``solve --batch F`` on both files for
      accuracy. Also its batched warm figure: several supports per call (``forward_batch``, as the
      daemon solves a face), each warm along trajectory.csv from evenly spread rows, per support;
      its results are bit for bit the one-at-a-time solve's (kinematics' batch tests), so the
      accuracy rows hold for it too. fsolve has no batched form: its row repeats the warm figure.
    * Accuracy, solver-neutral: the 8 residuals of every solution evaluated in mpmath at 40 digits
      (mm for the loop equations, rad for the two offsets; largest absolute value per row), and
      the height error against the mpmath-polished reference pose (reference_random.csv rows, and a
      continuation along the trajectory started from its S1 = S2 = 2100 row). The CLI prints 12
      decimals, so fsolve's angles are rounded the same way before the residual is taken; that
      rounding alone leaves residuals of up to about 2e-9 mm, the floor of this comparison.

Exit status: 0 done; 2 numpy/scipy missing; 3 shieldpose binary missing (the message gives the build
command); 4 the build, or shieldpose, failed or printed something unexpected.
"""

import argparse
import csv
import importlib.util
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REFERENCE_SCRIPT = REPO / "kinematics/tests/data/gen_reference.py"
REFERENCE_CSV = REPO / "kinematics/tests/data/reference_random.csv"
BUILD_COMMAND = ["cargo", "build", "--release", "-p", "shieldpose-tools"]
COLD_GUESS = (1.0, 1.0, 1.0, 3.0, 3.0, 3.0, 1.4, 1.4)
TRAJECTORY_ROWS = 2000
WARMUP_SOLVES = 50
# fsolve "converged" needs ier == 1 and max |f| below this (mm / rad). With its default xtol fsolve
# stops at residuals up to ~1e-4 mm on good solves; a diverged one is left at O(1) or more.
CONVERGED_RESIDUAL = 1e-3
# A solution is the reference pose when every angle agrees to this (mod 2 pi); the other real
# solutions of the equations (other assemblies) differ by tenths of a radian or more.
SAME_POSE_RAD = 1e-3
THETAS = [f"theta{i}_rad" for i in range(1, 9)]

# The listing's constants (mm, rad), verbatim.
THETA10 = math.pi - math.atan(265 / 478)
THETA9 = math.atan(360 / 1680)
AB_X, AB_Y = 546.5428 * math.cos(THETA10), 546.5428 * math.sin(THETA10)
IA_X, IA_Y = 1718.1385 * math.cos(THETA9), 1718.1385 * math.sin(THETA9)


def need_scipy():
    try:
        import numpy  # noqa: F401
        from scipy.optimize import fsolve
    except ImportError:
        print("numpy and scipy are needed: pip install scipy numpy", file=sys.stderr)
        sys.exit(2)
    return fsolve


class Model:
    """The mpmath model of the same equations, from kinematics/tests/data/gen_reference.py.

    ``g`` is that module (its Newton, continuation and linear solver); ``high`` and ``low`` are its
    support model in mpmath (DIGITS digits) and in floats.
    """

    def __init__(self):
        spec = importlib.util.spec_from_file_location("gen_reference", REFERENCE_SCRIPT)
        self.g = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(self.g)
        self.g.mp.dps = self.g.DIGITS
        self.mpf = self.g.mpf
        self.high = self.g.Support(self.g.Arith(True))
        self.low = self.g.Support(self.g.Arith(False))


def listing_equations(x, s1, s2):
    """The MATLAB listing's f(x), x = theta1..theta8, in its order (floats, for fsolve)."""
    t1, t2, t3, t4, t5, t6, t7, t8 = x
    c1, sn1 = math.cos(t1), math.sin(t1)
    c8, sn8 = math.cos(t8), math.sin(t8)
    return [
        990 * c1 + 260.4611 * math.cos(t3) - AB_X - 1125 * math.cos(t2),
        990 * sn1 + 260.4611 * math.sin(t3) - AB_Y - 1125 * math.sin(t2),
        850 * -1 + s1 * c8 - s2 * math.cos(t7) - 1080 * math.cos(t6),
        850 * 0 + s1 * sn8 - s2 * math.sin(t7) - 1080 * math.sin(t6),
        IA_X + 990 * c1 + 1175.3931 * math.cos(t4) + 1580 * math.cos(t5) - s1 * c8,
        IA_Y + 990 * sn1 + 1175.3931 * math.sin(t4) + 1580 * math.sin(t5) - s1 * sn8,
        0.00314 - t5 + t6,
        0.00122 - t3 + t4,
    ]


def listing_height(x, s1):
    return s1 * math.sin(x[7]) + 175 + 213 * math.sin(x[5] - math.pi / 2) + 2207 * math.sin(x[5])


# ---------------------------------------------------------------------------------------------
# inputs and references


def trajectory_inputs(rows):
    """S1, S2 (mm) along a smooth closed path through the workspace, as exact 6-decimal text."""
    out = []
    for k in range(rows):
        t = k / (rows - 1)
        mean = 1850 + 250 * math.cos(2 * math.pi * t)
        diff = 40 * math.sin(4 * math.pi * t)
        out.append((f"{mean + diff / 2:.6f}", f"{mean - diff / 2:.6f}"))
    return out


def random_reference_rows():
    with open(REFERENCE_CSV, newline="") as f:
        return [r for r in csv.DictReader(f) if r["kind"] == "forward" and r["status"] == "converged"]


def write_inputs(path, pairs):
    with open(path, "w", newline="") as f:
        f.write("front_mm,rear_mm\n")
        for s1, s2 in pairs:
            f.write(f"{s1},{s2}\n")


class Pose:
    """A reference solution: angles at high precision and its height."""

    def __init__(self, theta, height):
        self.theta, self.height = theta, height


def polish_all(model, pairs, float_solutions):
    """mpmath Newton from double-precision solutions of the right branch; returns Poses."""
    g, mpf = model.g, model.mpf
    _, jac = g.forward_system(model.low, list(float_solutions[0]), [float(v) for v in pairs[0]])
    det = g.solve_linear(jac, [0.0] * 8)[1]  # its sign labels the assembly branch
    poses = []
    for (s1, s2), th in zip(pairs, float_solutions):
        p = [mpf(s1), mpf(s2)]
        th_mp = g.polish(g.forward_system, model.high, th, p, det)
        poses.append(Pose(th_mp, model.high.height(th_mp, p[0])))
    return poses


def trajectory_references(model, pairs, start_row):
    """Continue the reference along the trajectory from the S1 = S2 = 2100 reference row."""
    if (float(pairs[0][0]), float(pairs[0][1])) != (2100.0, 2100.0):
        raise SystemExit("the trajectory must start at S1 = S2 = 2100 mm (the reference start)")
    th = [float(start_row[k]) for k in THETAS]
    sols, prev = [], (2100.0, 2100.0)
    for s1, s2 in pairs:
        here = (float(s1), float(s2))
        if here != prev:
            th, stop = model.g.track(model.g.forward_system, model.low, th, list(prev), list(here),
                                     (10.0, 10.0), 8)
            if th is None:
                raise SystemExit(f"reference continuation failed on the trajectory near {stop}")
        sols.append(th)
        prev = here
    return polish_all(model, pairs, sols)


# ---------------------------------------------------------------------------------------------
# accuracy (solver-neutral, mpmath)


def same_pose(theta_a, theta_b):
    two_pi = 2 * math.pi
    for a, b in zip(theta_a, theta_b):
        d = (float(a) - float(b)) % two_pi
        if min(d, two_pi - d) > SAME_POSE_RAD:
            return False
    return True


class Outcome:
    """One solver's results over one input set."""

    def __init__(self, label, n):
        self.label, self.n = label, n
        self.times_ns = []
        self.diverged = 0
        self.other_assembly = 0
        self.residuals = []
        self.height_errors = []
        self.failed_inputs = []

    def record(self, model, pair, theta, height, pose, converged):
        """Classify and measure one solution (theta as returned, height in mm)."""
        if not converged:
            self.diverged += 1
            self.failed_inputs.append(pair)
            return
        if not same_pose(theta, pose.theta):
            self.other_assembly += 1
            self.failed_inputs.append(pair)
            return
        mpf = model.mpf
        res = model.high.loop_residuals([mpf(t) for t in theta], mpf(pair[0]), mpf(pair[1]))
        self.residuals.append(float(max(abs(r) for r in res)))
        self.height_errors.append(abs(float(mpf(height) - pose.height)))

    @property
    def failures(self):
        return self.diverged + self.other_assembly


def percentile(values, q):
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(math.ceil(q * len(ordered))) - 1)]


# ---------------------------------------------------------------------------------------------
# fsolve


def run_fsolve(fsolve, model, label, pairs, poses, warm, passes):
    """Solve every input with fsolve (cold from COLD_GUESS, or warm along the rows).

    All ``passes`` passes are timed (the samples are pooled); the first pass is the one whose
    solutions are classified and measured (later passes repeat it exactly).
    """
    out = Outcome(label, len(pairs))
    floats = [(float(a), float(b)) for a, b in pairs]
    for s1, s2 in floats[:WARMUP_SOLVES]:  # warm-up: imports, caches, branch predictors
        fsolve(listing_equations, COLD_GUESS, args=(s1, s2), full_output=True)
    for pass_index in range(passes):
        guess = COLD_GUESS
        for pair, (s1, s2), pose in zip(pairs, floats, poses):
            t0 = time.perf_counter_ns()
            x, info, ier, _ = fsolve(listing_equations, guess, args=(s1, s2), full_output=True)
            out.times_ns.append(time.perf_counter_ns() - t0)
            converged = ier == 1 and max(abs(v) for v in info["fvec"]) < CONVERGED_RESIDUAL
            if pass_index == 0:  # angles rounded as the CLI prints them, for a like-for-like residual
                theta = [f"{v:.12f}" for v in x]
                out.record(model, pair, theta, listing_height(x, s1), pose, converged)
            if warm and converged:
                guess = x
    return out


# ---------------------------------------------------------------------------------------------
# shieldpose CLI


def run_cli(binary, args):
    try:
        done = subprocess.run([str(binary), *args], capture_output=True, text=True, check=False)
    except OSError as err:
        print(f"cannot run {binary}: {err}", file=sys.stderr)
        sys.exit(4)
    if done.returncode != 0:
        print(f"{binary} {' '.join(args)} exited with {done.returncode}:\n{done.stderr}", file=sys.stderr)
        sys.exit(4)
    return done.stdout


def rust_bench(binary, path, repeat):
    text = run_cli(binary, ["bench", "--input", str(path), "--repeat", str(repeat), "--json"])
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        print(f"shieldpose bench printed no JSON object:\n{text[:500]}", file=sys.stderr)
        sys.exit(4)


def rust_batch(binary, model, label, path, pairs, poses):
    text = run_cli(binary, ["solve", "--batch", str(path)])
    rows = list(csv.DictReader(text.splitlines()))
    if len(rows) != len(pairs) or (rows and not set(THETAS) <= set(rows[0])):
        print(f"shieldpose solve --batch gave {len(rows)} rows for {len(pairs)} inputs "
              f"or lacks theta columns", file=sys.stderr)
        sys.exit(4)
    out = Outcome(label, len(pairs))
    for row, pair, pose in zip(rows, pairs, poses):
        if abs(float(row["front_mm"]) - float(pair[0])) > 1e-9 or abs(float(row["rear_mm"]) - float(pair[1])) > 1e-9:
            print(f"shieldpose row {row['front_mm']},{row['rear_mm']} does not echo input {pair}", file=sys.stderr)
            sys.exit(4)
        converged = row["status"] == "converged"
        theta = [row[k] for k in THETAS] if converged else None
        out.record(model, pair, theta, row["height_mm"] if converged else None, pose, converged)
    return out


# ---------------------------------------------------------------------------------------------
# report


def fmt_ns(value):
    return "-" if value is None else f"{value / 1000:.2f} us"


def fmt_e(values, fn):
    return "-" if not values else f"{fn(values):.2e}"


def print_report(timing, accuracy, fsolve_cold, table1_failures, rust_inverse):
    print()
    print("== time per forward solve (median / p99) ==")
    print(f"{'case':<30}{'inputs':>8}{'fsolve':>24}{'shieldpose':>24}{'fsolve/shieldpose':>20}")
    for case, n, peer, rust in timing:
        ratio = f"{peer[0] / rust[0]:.1f}x" if rust else "-"
        rust_text = f"{fmt_ns(rust[0])} / {fmt_ns(rust[1])}" if rust else "(not run)"
        print(f"{case:<30}{n:>8}{fmt_ns(peer[0]) + ' / ' + fmt_ns(peer[1]):>24}{rust_text:>24}{ratio:>20}")
    if rust_inverse:
        print(f"{'inverse (shieldpose only)':<30}{'':>8}{'-':>24}"
              f"{fmt_ns(rust_inverse[0]) + ' / ' + fmt_ns(rust_inverse[1]):>24}")
    print()
    print("== failures and accuracy (mpmath, 40 digits; residual mm or rad, height error mm) ==")
    print(f"{'solver / inputs':<34}{'solves':>7}{'no conv':>9}{'other':>7}"
          f"{'max resid':>11}{'med resid':>11}{'max |dh|':>11}{'med |dh|':>11}")
    for o in accuracy:
        print(f"{o.label:<34}{o.n:>7}{o.diverged:>9}{o.other_assembly:>7}"
              f"{fmt_e(o.residuals, max):>11}{fmt_e(o.residuals, statistics.median):>11}"
              f"{fmt_e(o.height_errors, max):>11}{fmt_e(o.height_errors, statistics.median):>11}")
    print("(no conv = fsolve diverged / shieldpose status not converged; other = converged to a "
          "different\n real solution of the equations than the reference pose, i.e. another assembly)")
    print()
    shown = ", ".join(f"S1 = S2 = {s}" for s in table1_failures) or "none"
    print(f"fsolve cold from (1,1,1,3,3,3,1.4,1.4) fails on Table 1 at: {shown}")
    if fsolve_cold.failed_inputs:
        sample = "; ".join(f"{float(a):.1f}/{float(b):.1f}" for a, b in fsolve_cold.failed_inputs[:6])
        print(f"fsolve cold failures, first few S1/S2 (mm): {sample}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build", action="store_true", help="run " + " ".join(BUILD_COMMAND) + " first")
    parser.add_argument("--shieldpose", type=Path, default=REPO / "target/release/shieldpose",
                        help="shieldpose binary (default target/release/shieldpose)")
    parser.add_argument("--repeat", type=int, default=20, help="repeat count passed to shieldpose bench")
    parser.add_argument("--passes", type=int, default=3, help="timed fsolve passes over each input set")
    parser.add_argument("--peer-only", action="store_true", help="run the fsolve half only")
    parser.add_argument("--keep-inputs", type=Path, help="write the input CSVs here instead of a temp dir")
    args = parser.parse_args()

    fsolve = need_scipy()
    if args.build and subprocess.run(BUILD_COMMAND, cwd=REPO, check=False).returncode != 0:
        print(f"{' '.join(BUILD_COMMAND)} failed", file=sys.stderr)
        sys.exit(4)
    if not args.peer_only and not args.shieldpose.is_file():
        print(f"shieldpose binary not found at {args.shieldpose}; build it with\n"
              f"  (cd {REPO} && {' '.join(BUILD_COMMAND)})\nor run with --build, or --peer-only "
              f"for the fsolve half alone", file=sys.stderr)
        sys.exit(3)

    started = time.perf_counter()
    model = Model()
    random_rows = random_reference_rows()
    random_pairs = [(r["front_mm"], r["rear_mm"]) for r in random_rows]
    traj_pairs = trajectory_inputs(TRAJECTORY_ROWS)
    start_row = next(r for r in random_rows if float(r["front_mm"]) == float(r["rear_mm"]) == 2100.0)

    print("polishing references in mpmath ...", flush=True)
    random_poses = polish_all(model, random_pairs, [[float(r[k]) for k in THETAS] for r in random_rows])
    traj_poses = trajectory_references(model, traj_pairs, start_row)

    print("timing fsolve ...", flush=True)
    cold = run_fsolve(fsolve, model, "fsolve cold / random", random_pairs, random_poses, False, args.passes)
    warm = run_fsolve(fsolve, model, "fsolve warm / trajectory", traj_pairs, traj_poses, True, args.passes)
    table1 = [p[0] for p in random_pairs[:8] if p in cold.failed_inputs and p[0] == p[1]]
    table1 = [f"{float(s):.0f}" for s in table1]

    timing_rows = [
        ["cold (random.csv)", len(random_pairs), (statistics.median(cold.times_ns), percentile(cold.times_ns, 0.99)), None],
        ["warm (trajectory.csv)", len(traj_pairs), (statistics.median(warm.times_ns), percentile(warm.times_ns, 0.99)), None],
        # The daemon's way: several supports per call (forward_batch), per support; the peer has
        # no batched form, so its figure is the same per-solve warm time.
        ["warm, batched (trajectory.csv)", len(traj_pairs),
         (statistics.median(warm.times_ns), percentile(warm.times_ns, 0.99)), None],
    ]
    accuracy = [cold, warm]
    rust_inverse = None

    with tempfile.TemporaryDirectory(prefix="shieldpose-bench-") as tmp:
        folder = args.keep_inputs or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        traj_csv, random_csv = folder / "trajectory.csv", folder / "random.csv"
        write_inputs(traj_csv, traj_pairs)
        write_inputs(random_csv, random_pairs)
        if not args.peer_only:
            print(f"running {args.shieldpose} ...", flush=True)
            b_traj = rust_bench(args.shieldpose, traj_csv, args.repeat)
            b_rand = rust_bench(args.shieldpose, random_csv, args.repeat)
            timing_rows[0][3] = (b_rand["cold_forward_ns"]["median"], b_rand["cold_forward_ns"]["p99"])
            timing_rows[1][3] = (b_traj["warm_forward_ns"]["median"], b_traj["warm_forward_ns"]["p99"])
            timing_rows[2][3] = (b_traj["warm_batch_forward_ns"]["median"], b_traj["warm_batch_forward_ns"]["p99"])
            timing_rows[2][0] = f"warm, {b_traj['batch_supports']} per call (traj.)"
            rust_inverse = (b_traj["inverse_ns"]["median"], b_traj["inverse_ns"]["p99"])
            accuracy.append(rust_batch(args.shieldpose, model, "shieldpose solve / random", random_csv,
                                       random_pairs, random_poses))
            accuracy.append(rust_batch(args.shieldpose, model, "shieldpose solve / trajectory", traj_csv,
                                       traj_pairs, traj_poses))
        if args.keep_inputs:
            print(f"inputs kept in {folder}")

    print_report(timing_rows, accuracy, cold, table1, rust_inverse)
    if args.peer_only:
        print("\n--peer-only: shieldpose was not run")
    print(f"\ntotal {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
