#!/usr/bin/env python3
"""Independent high-precision reference solutions of the support's kinematic equations.

What this is
    A generator for ``reference_random.csv`` beside this file: forward solutions (front and rear
    column lengths -> height, canopy pitch and the eight link angles) and inverse solutions
    (height and pitch -> column lengths and angles) of the 8-equation system printed in the MATLAB
    listing of Sec. 1.2 of the paper (/work/shared/seed/column-length-attitude-paper.md), with the
    listing's constants verbatim. It is deliberately independent of the Rust solver: it shares no
    code with it and is built only from the paper's equations.

How to run
    python3 kinematics/tests/data/gen_reference.py            # rewrites reference_random.csv
    python3 kinematics/tests/data/gen_reference.py --out X.csv  # write elsewhere
    Needs Python 3 and mpmath (1.3 tested); the output is deterministic (fixed seed).

Method
    * The starting pose (S1 = S2 = 2100 mm, Table 1's first row) is found with a generic solver
      (mpmath.findroot) from a guess built from the pin positions in /work/shared/REFERENCE.md, then
      checked to be the intended assembly (canopy nearly level, columns nearly vertical, shield
      pins C and D above and behind the link base pins A and B) and to give h = 2467.1747 mm.
    * Every other row is reached by numerical continuation along the straight segment, in the
      input space, from that start to the row's input: an adaptive-step predictor/corrector in
      double precision that refuses to accept a step whose Newton corrector fails or whose
      Jacobian determinant changes sign (that would mean crossing a singular pose or jumping to
      another assembly branch). The end point is then polished by Newton's method in mpmath at
      ``DIGITS`` significant digits.
    * Forward inputs are drawn uniformly over the column stroke, 1193..2264 mm each. Poses that
      close with |pitch| > PITCH_LIMIT_DEG (15 deg) are dropped as not physical (the equations still
      close out to +66 deg head-up with the canopy tip 4.4 m above the floor).
    * A forward input whose path cannot be continued (the system has no real solution on this
      branch there: the path runs into a fold of the mechanism) is written with status
      ``cannot_close`` and empty output fields.
    * Inverse rows use the same 8 equations plus the height equation, with theta6 = pi - pitch fixed
      and (theta1..theta5, theta7, theta8, S1, S2) unknown. The equations know nothing of the
      column stroke, so an inverse row may ask for a column length outside 1193..2264 mm; such
      rows are kept (the script says how many there are).

What it checks (it exits non-zero if any check fails)
    * the starting pose is the intended assembly and matches Table 1 at S1 = S2 = 2100 mm;
    * all 8 Table 1 heights (REFERENCE.md) to 1e-4 mm;
    * the inverse table at pitch 0 (REFERENCE.md) to 1e-4 mm in both column lengths;
    * the largest residual of the equations over all converged rows, at full precision, is below
      1e-20 (residuals are in mm for the six loop equations and rad for the two offset equations).
    It prints the elapsed time and both the full-precision and the as-written (12-decimal) maximum
    residual.

CSV layout
    kind,status,front_mm,rear_mm,height_mm,pitch_deg,theta1_rad,...,theta8_rad
    kind is ``forward`` or ``inverse``; status is ``converged`` or ``cannot_close``. Numbers are
    printed with 12 decimals, angles normalised to [0, 2*pi), pitch = pi - theta6 in degrees
    (positive head-up). Rows: Table 1, stroke ends and a corner, random forward rows, the pitch-0
    inverse table, random inverse rows.
"""

import argparse
import csv
import math
import random
import sys
import time
from decimal import ROUND_HALF_EVEN, Decimal
from pathlib import Path

import mpmath
from mpmath import mp, mpf

DIGITS = 40
SEED = 20260509
STROKE_MM = (1193.0, 2264.0)
FORWARD_RANDOM_ROWS = 300
FORWARD_CANNOT_CLOSE_KEPT = 6
INVERSE_RANDOM_ROWS = 300
INVERSE_HEIGHT_MM = (1600.0, 2600.0)
INVERSE_PITCH_DEG = (-5.0, 5.0)
CHECK_TOLERANCE_MM = 1e-4
RESIDUAL_LIMIT = mpf("1e-20")

# Table 1 of the paper, checked in REFERENCE.md: S1 = S2 (mm) -> h (mm).
TABLE1 = [
    ("2100", "2467.1747"),
    ("2000", "2365.7415"),
    ("1900", "2265.1403"),
    ("1800", "2164.7995"),
    ("1700", "2064.3262"),
    ("1600", "1963.4376"),
    ("1500", "1861.9223"),
    ("1400", "1759.6215"),
]
# Inverse solution at pitch 0 (theta6 = pi), REFERENCE.md: h -> (S1, S2), all mm.
INVERSE_PITCH0 = [
    ("2500", "2119.2279", "2112.7192"),
    ("2490", "2109.2947", "2102.7123"),
    ("2300", "1919.9917", "1912.7910"),
    ("2100", "1720.4192", "1713.0513"),
    ("1900", "1521.3019", "1513.2717"),
    ("1700", "1323.0631", "1313.3377"),
]
# Stroke ends and corners: (S1, S2, expected status). The short-front/long-rear corner has no real
# solution (the straight path from S1 = S2 = 2100 runs into a fold of the mechanism). The opposite
# corner (2264, 1193) does close, at 66 deg head-up with the tip 4.4 m above the floor: not a
# physical pose, so it is not written (see PITCH_LIMIT_DEG).
FORWARD_CORNERS = [
    ("1193", "1193", "converged"),
    ("2264", "2264", "converged"),
    ("1193", "2264", "cannot_close"),
]
# The equations close from about -45..-53 deg (head-down, where the mechanism folds: the Jacobian
# determinant goes to zero and there is no real solution beyond) to beyond +66 deg
# (head-up, where the canopy has folded back past the shield line, theta5 < theta4, from about
# +22 deg on). A longwall canopy works within a few degrees of level, so random forward rows that
# close beyond this pitch are not physical poses and are dropped rather than written.
PITCH_LIMIT_DEG = 15.0

CSV_HEADER = (
    ["kind", "status", "front_mm", "rear_mm", "height_mm", "pitch_deg"]
    + [f"theta{i}_rad" for i in range(1, 9)]
)


class Arith:
    """The numeric type a computation runs in: plain floats (tracking) or mpmath (polishing)."""

    def __init__(self, high_precision):
        if high_precision:
            self.num, self.sin, self.cos, self.atan = mpf, mp.sin, mp.cos, mp.atan
            self.pi = +mp.pi
        else:
            self.num, self.sin, self.cos, self.atan = float, math.sin, math.cos, math.atan
            self.pi = math.pi


class Support:
    """The listing's constants (mm, rad), evaluated once in the given arithmetic.

    Loop 1 (four-bar): AC + CD = AB + BD; loop 2 (columns): HI + IG = HF + FG;
    loop 3 (shield/canopy): IA + AC + CE + EG = IG. Front column IG = S1 at theta8 from I = (0, 175),
    rear column HF = S2 at theta7, HI = 850 at pi.
    """

    def __init__(self, ar):
        n = ar.num
        self.ar = ar
        self.ac, self.cd, self.bd = n(990), n("260.4611"), n(1125)
        self.ce, self.eg, self.fg = n("1175.3931"), n(1580), n(1080)
        self.hi = n(850)
        theta10 = ar.pi - ar.atan(n(265) / n(478))
        theta9 = ar.atan(n(360) / n(1680))
        ab, ia = n("546.5428"), n("1718.1385")
        self.ab_x, self.ab_y = ab * ar.cos(theta10), ab * ar.sin(theta10)
        self.ia_x, self.ia_y = ia * ar.cos(theta9), ia * ar.sin(theta9)
        self.canopy_offset = n("0.00314")  # theta5 = theta6 + 0.00314
        self.shield_offset = n("0.00122")  # theta3 = theta4 + 0.00122
        self.base_y = n(175)
        self.tip_along, self.tip_normal = n(2207), n(213)

    def loop_residuals(self, th, s1, s2):
        """The listing's 8 equations, in its order, for angles th[0..7] = theta1..theta8."""
        ar = self.ar
        t1, t2, t3, t4, t5, t6, t7, t8 = th
        c1, s1_ = ar.cos(t1), ar.sin(t1)
        return [
            self.ac * c1 + self.cd * ar.cos(t3) - self.ab_x - self.bd * ar.cos(t2),
            self.ac * s1_ + self.cd * ar.sin(t3) - self.ab_y - self.bd * ar.sin(t2),
            # The listing writes 850 * -1 and 850 * 0 (cos pi, sin pi) literally.
            -self.hi + s1 * ar.cos(t8) - s2 * ar.cos(t7) - self.fg * ar.cos(t6),
            s1 * ar.sin(t8) - s2 * ar.sin(t7) - self.fg * ar.sin(t6),
            self.ia_x + self.ac * c1 + self.ce * ar.cos(t4) + self.eg * ar.cos(t5) - s1 * ar.cos(t8),
            self.ia_y + self.ac * s1_ + self.ce * ar.sin(t4) + self.eg * ar.sin(t5) - s1 * ar.sin(t8),
            self.canopy_offset - t5 + t6,
            self.shield_offset - t3 + t4,
        ]

    def loop_jacobian(self, th, s1, s2):
        """d(loop_residuals)/d(theta1..theta8, S1, S2): 8 rows of 10 entries."""
        ar = self.ar
        zero, one = ar.num(0), ar.num(1)
        t1, t2, t3, t4, t5, t6, t7, t8 = th
        s = [ar.sin(t) for t in th]
        c = [ar.cos(t) for t in th]
        rows = [[zero] * 10 for _ in range(8)]
        rows[0][0], rows[0][1], rows[0][2] = -self.ac * s[0], self.bd * s[1], -self.cd * s[2]
        rows[1][0], rows[1][1], rows[1][2] = self.ac * c[0], -self.bd * c[1], self.cd * c[2]
        rows[2][5], rows[2][6], rows[2][7] = self.fg * s[5], s2 * s[6], -s1 * s[7]
        rows[2][8], rows[2][9] = c[7], -c[6]
        rows[3][5], rows[3][6], rows[3][7] = -self.fg * c[5], -s2 * c[6], s1 * c[7]
        rows[3][8], rows[3][9] = s[7], -s[6]
        rows[4][0], rows[4][3], rows[4][4] = -self.ac * s[0], -self.ce * s[3], -self.eg * s[4]
        rows[4][7], rows[4][8] = s1 * s[7], -c[7]
        rows[5][0], rows[5][3], rows[5][4] = self.ac * c[0], self.ce * c[3], self.eg * c[4]
        rows[5][7], rows[5][8] = -s1 * c[7], -s[7]
        rows[6][4], rows[6][5] = -one, one
        rows[7][2], rows[7][3] = -one, one
        return rows

    def height(self, th, s1):
        """Listing: h = S1 sin(theta8) + 175 + 213 sin(theta6 - pi/2) + 2207 sin(theta6)."""
        ar = self.ar
        t6, t8 = th[5], th[7]
        return (s1 * ar.sin(t8) + self.base_y + self.tip_normal * ar.sin(t6 - ar.pi / 2)
                + self.tip_along * ar.sin(t6))


# Unknown vectors. Forward: z = (theta1..theta8), p = (S1, S2).
# Inverse: z = (theta1..theta5, theta7, theta8, S1, S2), p = (h, theta6).
INVERSE_COLUMNS = [0, 1, 2, 3, 4, 6, 7, 8, 9]  # loop_jacobian columns kept for the inverse


def forward_system(sup, z, p):
    """Residuals and Jacobian of the forward system (8 x 8)."""
    res = sup.loop_residuals(z, p[0], p[1])
    jac = [row[:8] for row in sup.loop_jacobian(z, p[0], p[1])]
    return res, jac


def inverse_angles(z, theta6):
    return [z[0], z[1], z[2], z[3], z[4], theta6, z[5], z[6]]


def inverse_system(sup, z, p):
    """Residuals and Jacobian of the inverse system (9 x 9): 8 loop equations + height."""
    ar = sup.ar
    h, theta6 = p
    th = inverse_angles(z, theta6)
    s1, s2 = z[7], z[8]
    res = sup.loop_residuals(th, s1, s2) + [sup.height(th, s1) - h]
    full = sup.loop_jacobian(th, s1, s2)
    jac = [[row[k] for k in INVERSE_COLUMNS] for row in full]
    height_row = [ar.num(0)] * 9
    height_row[6] = s1 * ar.cos(th[7])  # d h / d theta8
    height_row[7] = ar.sin(th[7])  # d h / d S1
    jac.append(height_row)
    return res, jac


def solve_linear(a, b):
    """Gaussian elimination with partial pivoting; returns (x, det). Works for float and mpf."""
    n = len(b)
    m = [list(row) + [b[i]] for i, row in enumerate(a)]
    det = 1
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if m[piv][col] == 0:
            return None, 0
        if piv != col:
            m[col], m[piv] = m[piv], m[col]
            det = -det
        det = det * m[col][col]
        inv = 1 / m[col][col]
        for r in range(col + 1, n):
            f = m[r][col] * inv
            if f:
                for k in range(col, n + 1):
                    m[r][k] -= f * m[col][k]
    x = [0] * n
    for r in range(n - 1, -1, -1):
        acc = m[r][n] - sum(m[r][k] * x[k] for k in range(r + 1, n))
        x[r] = acc / m[r][r]
    return x, det


def newton(system, sup, z, p, tol, max_iter):
    """Newton's method; returns (z, converged, det of the Jacobian at z, iterations)."""
    for it in range(1, max_iter + 1):
        res, jac = system(sup, z, p)
        dz, det = solve_linear(jac, [-r for r in res])
        if dz is None:
            return z, False, 0, it
        z = [zi + di for zi, di in zip(z, dz)]
        if max(abs(d) for d in dz) < tol:
            _, jac = system(sup, z, p)
            _, det = solve_linear(jac, [0] * len(z))
            return z, True, det, it
    return z, False, 0, max_iter


def sign(x):
    return (x > 0) - (x < 0)


def track(system, sup, z0, p0, p1, scale, n_angles):
    """Continue the solution z0 at parameters p0 along the straight segment to p1.

    ``scale`` gives, per parameter, the largest change allowed in one step; the first ``n_angles``
    unknowns are angles, and a step that moves one of them by more than 0.2 rad is refused as a
    jump to another branch. Returns (z, None) on success or (None, p_stop) with the last
    parameters reached when the path cannot be continued.
    """
    _, jac = system(sup, z0, p0)
    _, det0 = solve_linear(jac, [0.0] * len(z0))
    branch = sign(det0)
    n_steps = max(1.0, max(abs(b - a) / s for a, b, s in zip(p0, p1, scale)))
    dt_max = 1.0 / n_steps
    dt_min = dt_max * 2.0 ** -20
    t, dt = 0.0, dt_max
    z, z_prev, dt_prev = list(z0), None, None
    while t < 1.0:
        dt = min(dt, 1.0 - t)
        if z_prev is None:
            guess = z
        else:  # secant predictor along the path
            guess = [zi + (zi - zp) * (dt / dt_prev) for zi, zp in zip(z, z_prev)]
        p = [a + (b - a) * (t + dt) for a, b in zip(p0, p1)]
        z_new, ok, det, _ = newton(system, sup, guess, p, 1e-11, 8)
        jump = max(abs(a - b) for a, b in zip(z_new[:n_angles], z)) if ok else math.inf
        if ok and sign(det) == branch and jump < 0.2:
            z_prev, z, dt_prev = z, z_new, dt
            t += dt
            dt = min(2.0 * dt, dt_max)
        else:
            dt *= 0.5
            if dt < dt_min:
                return None, [a + (b - a) * t for a, b in zip(p0, p1)]
    return z, None


def polish(system, sup_mp, z, p, branch_det):
    """Newton in mpmath from a double-precision solution; checks it stays on the same branch."""
    z_mp = [mpf(v) for v in z]
    p_mp = [v if isinstance(v, mpmath.mpf) else mpf(v) for v in p]
    tol = mpf(10) ** (-(DIGITS - 8))
    z_out, ok, det, _ = newton(system, sup_mp, z_mp, p_mp, tol, 20)
    if not ok or sign(det) != sign(branch_det):
        raise RuntimeError(f"mpmath polishing failed at p = {[float(v) for v in p]}")
    if max(abs(a - b) for a, b in zip(z_out, z_mp)) > 1e-6:
        raise RuntimeError(f"polishing moved the solution (branch jump?) at p = {p}")
    return z_out


def normalise(angle):
    two_pi = 2 * mp.pi
    return angle - two_pi * mpmath.floor(angle / two_pi)


def points(th, s1, sup):
    """Pin positions (x, y) in mm, floor frame, from the angles (for the assembly check)."""
    i = (0.0, float(sup.base_y))
    a = (i[0] + float(sup.ia_x), i[1] + float(sup.ia_y))
    b = (a[0] + float(sup.ab_x), a[1] + float(sup.ab_y))
    c = (a[0] + 990 * math.cos(th[0]), a[1] + 990 * math.sin(th[0]))
    d = (c[0] + 260.4611 * math.cos(th[2]), c[1] + 260.4611 * math.sin(th[2]))
    g = (s1 * math.cos(th[7]), i[1] + s1 * math.sin(th[7]))
    return {"A": a, "B": b, "C": c, "D": d, "G": g}


def start_pose(sup_mp):
    """Solve S1 = S2 = 2100 with a generic solver from a guess made of the described pin positions."""
    s = mpf(2100)
    a = (float(sup_mp.ia_x), 175 + float(sup_mp.ia_y))
    b = (a[0] + float(sup_mp.ab_x), a[1] + float(sup_mp.ab_y))
    c, g = (2173.5, 1393.2), (-175.2, 2267.7)  # REFERENCE brief: shield pin C, canopy socket G
    h_col = (850.0, 175.0)
    t6 = math.pi
    t5 = t6 + 0.00314
    e = (g[0] - 1580 * math.cos(t5), g[1] - 1580 * math.sin(t5))
    t4 = math.atan2(e[1] - c[1], e[0] - c[0])
    t3 = t4 + 0.00122
    d = (c[0] + 260.4611 * math.cos(t3), c[1] + 260.4611 * math.sin(t3))
    f = (g[0] - 1080 * math.cos(t6), g[1] - 1080 * math.sin(t6))
    guess = [
        math.atan2(c[1] - a[1], c[0] - a[0]),
        math.atan2(d[1] - b[1], d[0] - b[0]),
        t3, t4, t5, t6,
        math.atan2(f[1] - h_col[1], f[0] - h_col[0]),
        math.atan2(g[1] - 175.0, g[0]),
    ]
    sol = mpmath.findroot(lambda *th: sup_mp.loop_residuals(list(th), s, s), guess)
    th = [sol[k] for k in range(8)]
    pts = points([float(v) for v in th], 2100.0, sup_mp)
    checks = {
        "theta6 within 0.1 rad of pi": abs(th[5] - mp.pi) < 0.1,
        "theta7 within 0.2 rad of pi/2": abs(th[6] - mp.pi / 2) < 0.2,
        "theta8 within 0.2 rad of pi/2": abs(th[7] - mp.pi / 2) < 0.2,
        "C above and behind A": pts["C"][1] > pts["A"][1] and pts["C"][0] > pts["A"][0],
        "D above and behind B": pts["D"][1] > pts["B"][1] and pts["D"][0] > pts["B"][0],
        "C near (2173.5, 1393.2)": math.dist(pts["C"], c) < 1.0,
        "G near (-175.2, 2267.7)": math.dist(pts["G"], g) < 1.0,
    }
    failed = [k for k, ok in checks.items() if not ok]
    if failed:
        fail(f"start pose at S1 = S2 = 2100 is not the intended assembly: {failed}")
    return th


def fail(message):
    print(f"FAILED: {message}", file=sys.stderr)
    sys.exit(1)


def fixed(value, places=12):
    """Exact decimal rendering of an mpf/float/str with ``places`` decimals (round half even)."""
    text = mpmath.nstr(mpf(value), DIGITS, strip_zeros=False) if not isinstance(value, str) else value
    return format(Decimal(text).quantize(Decimal(1).scaleb(-places), rounding=ROUND_HALF_EVEN), "f")


def draw(rng, lo, hi):
    """A uniform draw rounded to 6 decimals, returned as text so that the CSV input is exact."""
    return f"{rng.uniform(lo, hi):.6f}"


class Reference:
    """Holds the starting solution and solves forward/inverse rows by continuation."""

    def __init__(self):
        self.sup_f = Support(Arith(False))
        self.sup_mp = Support(Arith(True))
        th0 = [float(v) for v in start_pose(self.sup_mp)]
        self.s_start = mpf(2100)
        # The sign of the Jacobian determinant labels the assembly branch; every step keeps it.
        _, jac = forward_system(self.sup_f, th0, [2100.0, 2100.0])
        self.forward_det = solve_linear(jac, [0.0] * 8)[1]
        self.th0 = polish(forward_system, self.sup_mp, th0, [self.s_start, self.s_start],
                          self.forward_det)
        h0 = self.sup_mp.height(self.th0, self.s_start)
        self.inv_p0 = [float(h0), float(self.th0[5])]
        self.inv_z0 = [float(self.th0[k]) for k in (0, 1, 2, 3, 4, 6, 7)] + [2100.0, 2100.0]
        _, jac = inverse_system(self.sup_f, self.inv_z0, self.inv_p0)
        self.inverse_det = solve_linear(jac, [0.0] * 9)[1]
        self.failures = []
        self.dropped_pitches = []

    def forward(self, s1_text, s2_text):
        """Returns a CSV row dict for the forward problem (status converged or cannot_close)."""
        s1, s2 = mpf(s1_text), mpf(s2_text)
        z, stop = track(forward_system, self.sup_f, [float(v) for v in self.th0],
                        [2100.0, 2100.0], [float(s1), float(s2)], (10.0, 10.0), 8)
        row = {"kind": "forward", "front_mm": fixed(s1_text), "rear_mm": fixed(s2_text)}
        if z is None:
            self.failures.append(("forward", s1_text, s2_text, stop))
            row["status"] = "cannot_close"
            return row, None
        th = polish(forward_system, self.sup_mp, z, [s1, s2], self.forward_det)
        th = [normalise(t) for t in th]
        res = self.sup_mp.loop_residuals(th, s1, s2)
        h = self.sup_mp.height(th, s1)
        row.update(status="converged", height_mm=fixed(h), pitch_deg=fixed(mp.degrees(mp.pi - th[5])))
        row.update({f"theta{i + 1}_rad": fixed(t) for i, t in enumerate(th)})
        return row, max(abs(r) for r in res)

    def inverse(self, h_text, pitch_text):
        """Returns a CSV row dict for the inverse problem; theta6 = pi - pitch."""
        h = mpf(h_text)
        theta6 = mp.pi - mp.radians(mpf(pitch_text))
        z, stop = track(inverse_system, self.sup_f, self.inv_z0, self.inv_p0,
                        [float(h), float(theta6)], (10.0, 0.01), 7)
        row = {"kind": "inverse", "height_mm": fixed(h_text), "pitch_deg": fixed(pitch_text)}
        if z is None:
            self.failures.append(("inverse", h_text, pitch_text, stop))
            row["status"] = "cannot_close"
            return row, None
        z = polish(inverse_system, self.sup_mp, z, [h, theta6], self.inverse_det)
        s1, s2 = z[7], z[8]
        th = [normalise(t) for t in inverse_angles(z[:7], theta6)]
        res = self.sup_mp.loop_residuals(th, s1, s2) + [self.sup_mp.height(th, s1) - h]
        row.update(status="converged", front_mm=fixed(s1), rear_mm=fixed(s2))
        row.update({f"theta{i + 1}_rad": fixed(t) for i, t in enumerate(th)})
        return row, max(abs(r) for r in res)


def written_residual(row, sup_mp):
    """Residual of the equations evaluated with the row's values as written (12 decimals)."""
    th = [mpf(row[f"theta{i}_rad"]) for i in range(1, 9)]
    s1, s2 = mpf(row["front_mm"]), mpf(row["rear_mm"])
    res = sup_mp.loop_residuals(th, s1, s2) + [sup_mp.height(th, s1) - mpf(row["height_mm"])]
    return max(abs(r) for r in res)


def generate(seed, pitch_limit_deg):
    """All rows, checks applied. Returns (rows, max full-precision residual)."""
    ref = Reference()
    rng = random.Random(seed)
    rows, residuals = [], []

    def add(row_res):
        row, res = row_res
        rows.append(row)
        if res is not None:
            residuals.append(res)
        return row

    for s_text, h_text in TABLE1:
        row = add(ref.forward(s_text, s_text))
        if row["status"] != "converged" or abs(mpf(row["height_mm"]) - mpf(h_text)) > CHECK_TOLERANCE_MM:
            fail(f"Table 1 at S1 = S2 = {s_text}: h = {row.get('height_mm')} (paper {h_text})")
    for s1_text, s2_text, expected in FORWARD_CORNERS:
        row = add(ref.forward(s1_text, s2_text))
        if row["status"] != expected:
            fail(f"stroke corner S1 = {s1_text}, S2 = {s2_text}: {row['status']}, expected {expected}")

    converged = cannot_close = 0
    while converged < FORWARD_RANDOM_ROWS:
        row, res = ref.forward(draw(rng, *STROKE_MM), draw(rng, *STROKE_MM))
        if row["status"] == "converged":
            if abs(float(row["pitch_deg"])) <= pitch_limit_deg:
                converged += 1
                add((row, res))
            else:
                ref.dropped_pitches.append(float(row["pitch_deg"]))
        elif cannot_close < FORWARD_CANNOT_CLOSE_KEPT:
            cannot_close += 1
            add((row, res))

    for h_text, s1_text, s2_text in INVERSE_PITCH0:
        row = add(ref.inverse(h_text, "0"))
        if (row["status"] != "converged"
                or abs(mpf(row["front_mm"]) - mpf(s1_text)) > CHECK_TOLERANCE_MM
                or abs(mpf(row["rear_mm"]) - mpf(s2_text)) > CHECK_TOLERANCE_MM):
            fail(f"inverse at h = {h_text}, pitch 0: S1 = {row.get('front_mm')}, "
                 f"S2 = {row.get('rear_mm')} (reference {s1_text}, {s2_text})")
    for _ in range(INVERSE_RANDOM_ROWS):
        add(ref.inverse(draw(rng, *INVERSE_HEIGHT_MM), draw(rng, *INVERSE_PITCH_DEG)))
    return rows, residuals, ref


def summarise(rows, ref):
    forward = [r for r in rows if r["kind"] == "forward" and r["status"] == "converged"]
    pitches = [float(r["pitch_deg"]) for r in forward]
    print(f"forward rows: {sum(r['kind'] == 'forward' for r in rows)} "
          f"({len(forward)} converged), pitch range {min(pitches):.2f} .. {max(pitches):.2f} deg")
    inverse = [r for r in rows if r["kind"] == "inverse" and r["status"] == "converged"]
    outside = [r for r in inverse
               if not all(STROKE_MM[0] <= float(r[k]) <= STROKE_MM[1] for k in ("front_mm", "rear_mm"))]
    print(f"inverse rows: {sum(r['kind'] == 'inverse' for r in rows)} ({len(inverse)} converged, "
          f"{len(outside)} need a column length outside the {STROKE_MM[0]:.0f}..{STROKE_MM[1]:.0f} mm stroke)")
    if ref.dropped_pitches:
        print(f"dropped {len(ref.dropped_pitches)} random forward draws that close beyond the pitch "
              f"limit (pitch {min(ref.dropped_pitches):.1f} .. {max(ref.dropped_pitches):.1f} deg)")
    written = {(r["kind"], r["front_mm"], r["rear_mm"]) for r in rows if r["status"] == "cannot_close"}
    print(f"{len(ref.failures)} inputs cannot close ({len(written)} written), for example:")
    for kind, a, b, stop in ref.failures:
        if (kind, fixed(a), fixed(b)) in written:
            print(f"  {kind} ({a}, {b}): continuation stopped at ({stop[0]:.3f}, {stop[1]:.3f})")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("reference_random.csv"))
    parser.add_argument("--seed", type=int, default=SEED)
    parser.add_argument("--pitch-limit", type=float, default=PITCH_LIMIT_DEG,
                        help="largest |pitch| (deg) of a random forward row kept as physical")
    args = parser.parse_args()

    mp.dps = DIGITS
    started = time.perf_counter()
    rows, residuals, ref = generate(args.seed, args.pitch_limit)
    max_res = max(residuals)
    if max_res > RESIDUAL_LIMIT:
        fail(f"max residual {mpmath.nstr(max_res, 5)} exceeds {RESIDUAL_LIMIT}")
    written = max(written_residual(r, ref.sup_mp) for r in rows if r["status"] == "converged")

    with open(args.out, "w", newline="") as out:
        writer = csv.DictWriter(out, fieldnames=CSV_HEADER, restval="", lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)

    summarise(rows, ref)
    print("Table 1 (8 rows) and the pitch-0 inverse table (6 rows) agree with REFERENCE.md to 1e-4 mm")
    print(f"max residual of the equations over {len(residuals)} converged rows: "
          f"{mpmath.nstr(max_res, 3)} (at {DIGITS} digits)")
    print(f"max residual with the values as written (12 decimals): {mpmath.nstr(written, 3)}")
    print(f"wrote {len(rows)} rows to {args.out} in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
