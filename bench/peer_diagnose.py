#!/usr/bin/env python3
"""Benchmark peer of `shieldpose diagnose`: SciPy's least_squares on the full nonlinear model.

What this is
    The diagnosis fits every subset of four effects (16 models) to a reference dataset, each on
    its training blocks and on all rows, with a first-order model of each effect about the rigid
    pose (dh = J dS + ...). This peer fits one of those models the straightforward way, sharing no
    code with the Rust side: the column compression of Eq. (17) of the paper and constant offsets
    of the two length sensors, solved through the full nonlinear forward kinematics (the paper's 8
    equations, ``scipy.optimize.fsolve`` per row, as in bench/peer_fsolve.py) inside
    ``scipy.optimize.least_squares(method="lm")`` (MINPACK's Levenberg-Marquardt, finite-difference
    Jacobian). Two figures come out of one run:
    * speed: the peer's time for that one model against the Rust diagnosis's time for all of its
      work on the same rows (16 models, their withheld blocks, the noise passes), both on this
      machine in the same run;
    * accuracy: the peer's bulk modulus and offsets against the diagnosis's, in units of the
      diagnosis's own 95 % interval: a check, by an independent nonlinear solver, that the
      first-order effect model loses nothing the data can see.

How to run (from anywhere; paths are relative to the repository)
    python3 bench/peer_diagnose.py --build        # cargo build --release -p shieldpose-tools first
    python3 bench/peer_diagnose.py                # use an existing target/release/shieldpose
    python3 bench/peer_diagnose.py --datasets DIR # diagnose saved blind datasets (no generation)
    Needs numpy and scipy (``pip install scipy numpy``).

Inputs
    The twin's blind datasets (``shieldpose diagnose --blind-check 40 --blind-noise precise --seed S
    --blind-save DIR``, seeds 1 and 3 by default: about 50 s each; progress is printed), of which
    those whose hidden truth is exactly compression + sensor offsets are used (datasets 28 of seed
    1, 15 and 20 of seed 3: 400 rows each, reference noise 0.3 mm / 0.03 deg). Only these have a
    truth the peer's model spans; on the others it would fit a wrong model.

What it measures
    * shieldpose: wall time of ``diagnose --input F --json`` (the process, start-up included),
      median of --repeat runs.
    * peer: wall time of the least_squares fit (3 parameters: beta_e, front and rear offset; start
      beta_e = 1820 MPa of REFERENCE.md, offsets 0), median of --repeat fits, each from a fresh start.
      Each residual evaluation solves every row's kinematics with fsolve, warm from that row's
      solution of the previous evaluation (the first from a continuation over the rows).
      Residuals weighted by the reference noise (0.3 mm, 0.03 deg).
    * both fits' parameters against the truth and against each other.

Exit status: 0 done; 2 numpy/scipy missing; 3 shieldpose binary missing; 4 the build, the blind
generation or a diagnosis failed, or the peer's kinematics did not converge on a row.
"""

import argparse
import csv
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from peer_fsolve import (  # noqa: E402
    BUILD_COMMAND,
    COLD_GUESS,
    CONVERGED_RESIDUAL,
    REPO,
    listing_equations,
    listing_height,
)

# Column of REFERENCE.md (Sec. 6.1, Table 5): areas mm^2, effective stroke and dead length mm.
A1_MM2 = 41547.5628
A2_MM2 = 6911.5038
STROKE_MM = 1071.0
DEAD_MM = 1193.0  # oil height L1 = L0 - 1193 (Eq. 18)
BETA_START_MPA = 1820.0
SIGMA_H_MM, SIGMA_PITCH_DEG = 0.3, 0.03
DEFAULT_SEEDS = (1, 3)


def stiffness_n_per_mm(beta_mpa, length_mm):
    """Eq. (17): k = beta A1 / L1 + beta A2 / (L - L1), one column."""
    l1 = length_mm - DEAD_MM
    if not 0.0 < l1 < STROKE_MM:
        raise ValueError(f"column length {length_mm:.1f} mm leaves the stroke")
    return beta_mpa * A1_MM2 / l1 + beta_mpa * A2_MM2 / (STROKE_MM - l1)


def real_length_mm(known_mm, offset_mm, pressure_mpa, beta_mpa):
    """The real column length under the load: the sensor reads ``offset`` long, and the column
    is shorter than its known length by c = p A1 / k(real), solved by fixed-point iteration."""
    base = known_mm - offset_mm
    c = 0.0
    for _ in range(6):
        c = pressure_mpa * A1_MM2 / stiffness_n_per_mm(beta_mpa, base - c)
    return base - c


class Peer:
    """The nonlinear model of one dataset: rows, and each row's last kinematic solution."""

    def __init__(self, fsolve, rows):
        self.fsolve = fsolve
        self.rows = rows
        self.theta = [None] * len(rows)
        self.evaluations = 0
        self._seed_solutions()

    def solve(self, guess, s1, s2):
        x, info, ier, _ = self.fsolve(listing_equations, guess, args=(s1, s2), full_output=True)
        # Converged as peer_fsolve.py counts it: ier == 1 and max |f| within CONVERGED_RESIDUAL.
        if ier != 1 or max(abs(v) for v in info["fvec"]) > CONVERGED_RESIDUAL:
            raise RuntimeError(f"fsolve did not converge at S1 = {s1:.3f}, S2 = {s2:.3f} mm")
        return list(x)

    def _seed_solutions(self):
        """A continuation over the rows, nearest first, from the listing's cold guess at the row
        nearest S1 = S2 = 2100 mm (where that guess lands on the right assembly)."""
        order = sorted(range(len(self.rows)), key=lambda i: abs(self.rows[i]["s1"] - 2100) + abs(self.rows[i]["s2"] - 2100))
        prev = list(COLD_GUESS)
        for i in order:
            prev = self.solve(prev, self.rows[i]["s1"], self.rows[i]["s2"])
            self.theta[i] = prev

    def residuals(self, params):
        beta, o1, o2 = params
        self.evaluations += 1
        out = []
        for i, r in enumerate(self.rows):
            s1 = real_length_mm(r["s1"], o1, r["p1"], beta)
            s2 = real_length_mm(r["s2"], o2, r["p2"], beta)
            x = self.solve(self.theta[i], s1, s2)
            self.theta[i] = x
            h = listing_height(x, s1)
            pitch = math.degrees(math.pi - x[5])
            out.append((r["h"] - h) / SIGMA_H_MM)
            out.append((r["pitch"] - pitch) / SIGMA_PITCH_DEG)
        return out


def read_rows(path):
    with open(path, newline="") as f:
        return [
            {
                "s1": float(r["s_front_mm"]),
                "s2": float(r["s_rear_mm"]),
                "p1": float(r["p_front_mpa"]),
                "p2": float(r["p_rear_mpa"]),
                "h": float(r["h_meas_mm"]),
                "pitch": float(r["pitch_meas_deg"]),
            }
            for r in csv.DictReader(f)
        ]


def fit_peer(fsolve, least_squares, rows):
    """One fit from a fresh start; returns (seconds, params, evaluations)."""
    t0 = time.perf_counter()
    peer = Peer(fsolve, rows)
    fit = least_squares(peer.residuals, [BETA_START_MPA, 0.0, 0.0], method="lm", x_scale=[100.0, 1.0, 1.0])
    seconds = time.perf_counter() - t0
    if not fit.success:
        raise RuntimeError(f"least_squares did not converge: {fit.message}")
    return seconds, list(fit.x), peer.evaluations


def diagnose(binary, path):
    """One `shieldpose diagnose --json` run; returns (seconds, JSON)."""
    t0 = time.perf_counter()
    run = subprocess.run([str(binary), "diagnose", "--input", str(path), "--json"], capture_output=True, text=True)
    seconds = time.perf_counter() - t0
    if run.returncode != 0:
        print(f"shieldpose diagnose failed on {path}:\n{run.stderr}", file=sys.stderr)
        sys.exit(4)
    return seconds, json.loads(run.stdout)


def effect_params(d):
    """The diagnosis's (beta_e, front, rear offset) and their 95 % intervals; None when it did not
    name both effects."""
    sel = {e["name"]: e for e in d["effects"] if e["selected"]}
    if set(d["verdict"]) != {"compression", "sensor_offset"}:
        return None
    c, o = sel["compression"], sel["sensor_offset"]
    values = [c["params"]["beta_e_mpa"], o["params"]["front_offset_mm"], o["params"]["rear_offset_mm"]]
    cis = [c["ci95"]["beta_e_mpa"], o["ci95"]["front_offset_mm"], o["ci95"]["rear_offset_mm"]]
    return values, cis


def generate(binary, seeds, out_dir):
    paths = []
    for seed in seeds:
        d = out_dir / f"seed{seed}"
        d.mkdir(parents=True, exist_ok=True)
        print(f"making the twin's 40 precise blind datasets of seed {seed} (about 50 s) ...", flush=True)
        cmd = [str(binary), "diagnose", "--blind-check", "40", "--blind-noise", "precise", "--seed", str(seed),
               "--blind-save", str(d)]
        run = subprocess.run(cmd, capture_output=True, text=True)
        # Exit 1 is a blind check that ran and missed one of the targets: its datasets are
        # whole all the same. Anything else is a failure.
        if run.returncode not in (0, 1) or not list(d.glob("*.truth.json")):
            print("the blind generation failed: " + " ".join(cmd) + "\n" + run.stderr, file=sys.stderr)
            sys.exit(4)
        paths.append(d)
    return paths


def matching(dirs):
    """The saved datasets whose truth is exactly compression + sensor offsets, with their truth."""
    out = []
    for d in dirs:
        for truth_path in sorted(Path(d).glob("*.truth.json"), key=lambda p: int(p.name.split("-")[1].split(".")[0])):
            t = json.loads(truth_path.read_text())["truth"]
            named = [k for k in ("beta_e_mpa", "clearance_mm", "elastic_mm_per_mn", "offsets_mm") if t.get(k) is not None]
            if named == ["beta_e_mpa", "offsets_mm"]:
                csv_path = truth_path.with_name(truth_path.name.replace(".truth.json", ".csv"))
                out.append((csv_path, [t["beta_e_mpa"], *t["offsets_mm"]]))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--build", action="store_true", help="run " + " ".join(BUILD_COMMAND) + " first")
    parser.add_argument("--shieldpose", type=Path, default=REPO / "target/release/shieldpose",
                        help="shieldpose binary (default: target/release/shieldpose)")
    parser.add_argument("--datasets", type=Path, action="append",
                        help="directory of saved blind datasets (repeatable); default: make them")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(DEFAULT_SEEDS),
                        help="blind-check seeds to make datasets from (default: 1 3)")
    parser.add_argument("--repeat", type=int, default=3, help="timed runs of each side per dataset (median)")
    args = parser.parse_args()

    try:
        import numpy  # noqa: F401
        from scipy.optimize import fsolve, least_squares
    except ImportError:
        print("numpy and scipy are needed: pip install scipy numpy", file=sys.stderr)
        sys.exit(2)
    if args.build and subprocess.run(BUILD_COMMAND, cwd=REPO).returncode != 0:
        sys.exit(4)
    if not args.shieldpose.exists():
        print(f"{args.shieldpose} is missing: run {' '.join(BUILD_COMMAND)} (or pass --build)", file=sys.stderr)
        sys.exit(3)

    with tempfile.TemporaryDirectory() as tmp:
        dirs = args.datasets or generate(args.shieldpose, args.seeds, Path(tmp))
        cases = matching(dirs)
        if not cases:
            print("no dataset with the truth compression + sensor_offset in " + ", ".join(map(str, dirs)),
                  file=sys.stderr)
            sys.exit(4)
        print(f"{len(cases)} datasets with the truth compression + sensor_offset\n")
        names = ["beta_e MPa", "front offset mm", "rear offset mm"]
        ratios = []
        for path, truth in cases:
            rows = read_rows(path)
            ours = [diagnose(args.shieldpose, path) for _ in range(args.repeat)]
            d = ours[0][1]
            found = effect_params(d)
            try:
                peer = [fit_peer(fsolve, least_squares, rows) for _ in range(args.repeat)]
            except (RuntimeError, ValueError) as e:
                print(f"{path}: the peer failed: {e}", file=sys.stderr)
                sys.exit(4)
            t_ours = statistics.median(t for t, _ in ours)
            t_peer = statistics.median(t for t, _, _ in peer)
            ratios.append(t_peer / t_ours)
            _, peer_params, evaluations = peer[0]
            print(f"{path.parent.name}/{path.name}: {len(rows)} rows, verdict {' + '.join(d['verdict']) or 'rigid'}")
            print(f"  shieldpose diagnose (16 models, withheld blocks, noise): {t_ours:.3f} s "
                  f"(runs {', '.join(f'{t:.3f}' for t, _ in ours)})")
            print(f"  peer least_squares, this one model: {t_peer:.3f} s "
                  f"({evaluations} evaluations of {len(rows)} fsolve solves; runs "
                  f"{', '.join(f'{t:.3f}' for t, _, _ in peer)})  -> peer / ours {t_peer / t_ours:.1f}x")
            for k, name in enumerate(names):
                line = f"  {name:16} truth {truth[k]:10.4f}   peer {peer_params[k]:10.4f}"
                if found:
                    (values, cis) = found
                    half = 0.5 * (cis[k][1] - cis[k][0])
                    line += (f"   ours {values[k]:10.4f} +- {half:.4f} (95 %)"
                             f"   ours - peer = {(values[k] - peer_params[k]) / half:+.2f} half-widths")
                print(line)
            if not found:
                print("  (the diagnosis did not name exactly compression + sensor_offset: no parameter comparison)")
        print(f"\npeer / ours time: {', '.join(f'{r:.1f}x' for r in ratios)}")


if __name__ == "__main__":
    main()
