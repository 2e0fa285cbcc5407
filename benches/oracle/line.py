#!/usr/bin/env python3
"""The reference implementation of docs/method.md's straight-line quantisation.

A plain-Python planner of the paper's incremental straight-line method,
(3.5)-(3.9) horizontal and (3.10)-(3.13) vertical, for a planar arm profile
(profiles/rm101.toml): each increment changes theta2 by the differential
estimate quantised to whole shoulder steps, INT(v + 0.5); theta3 is solved on
the line for the new theta2 and its change quantised to whole elbow steps;
the differential wrist follows the forearm, rounded per increment.

It does the same floating-point operations in the same order as armscript's
planner (src/kinematics/planar/line.rs), with the same libm underneath
(CPython's math module), so its step commands are the same, step for step:
benches/oracle/run.sh checks that on Figures 7 and 9 and times both.

    python3 line.py fig7 190          # the step commands, one CSV row each
    python3 line.py fig7 190 --d 0.5      # the same, 0.5 mm an increment
    python3 line.py fig7 190 --repeat 200 # plan it 200 times, print nothing
    python3 line.py fig7 190 --time 200   # plan it 200 times: increments/s

Only what the figures need: lines of a given count of increments from a
joint move out of home, without the run's sensors or world.
"""

import math
import sys
import time
import tomllib
from pathlib import Path

SHOULDER, ELBOW, WRIST_A, WRIST_B = 1, 2, 3, 4
MOTORS = 6


def radians(d):
    # As Rust's f64::to_radians: d * (pi / 180).
    return d * (math.pi / 180.0)


def degrees(r):
    # As Rust's f64::to_degrees: r * (180 / pi).
    return r * (180.0 / math.pi)


def half_up(v):
    """INT(v + 0.5), the paper's rounding (floor of v + 0.5)."""
    return math.floor(v + 0.5)


def half_away(v):
    """Rust's f64::round: halves away from zero."""
    a = abs(v)
    f = math.floor(a)
    r = f + 1 if a - f >= 0.5 else f
    return int(math.copysign(r, v)) if r else 0


class Planar:
    """The planar arm of a profile: links, step sizes, home, limits."""

    def __init__(self, profile):
        p = tomllib.loads(Path(profile).read_text())
        dirs = p.get("direction", [1] * MOTORS)
        d = lambda i: dirs[i] if i < len(dirs) else 1
        self.l2 = p["links"]["upper_arm_mm"]
        self.l3 = p["links"]["forearm_mm"]
        self.step_shoulder = d(1) * p["steps"]["shoulder_deg"]
        self.step_elbow = d(2) * p["steps"]["elbow_deg"]
        self.step_wrist = p["steps"]["wrist_deg"]
        self.dir_a, self.dir_b = d(3), d(4)
        self.home_shoulder = p["home"]["shoulder_deg"]
        self.home_elbow = p["home"]["elbow_deg"]
        lim = p["limits"]
        self.lim_shoulder = lim["shoulder_deg"]
        self.lim_elbow = lim["elbow_deg"]
        self.lim_wrist = lim["wrist_deg"]
        st = p["straight"]
        self.min_elbow = st["min_elbow_deg"]
        self.min_forearm_sin = math.sin(radians(st["min_forearm_deg"]))
        if st.get("wrist", "per-increment") != "per-increment":
            raise SystemExit("only the per-increment wrist (the paper's) is planned here")
        if p.get("kinematics", {}).get("elbow", "relative") != "relative":
            raise SystemExit("only the relative elbow (the RM-101's) is planned here")

    def shoulder_deg(self, n):
        return self.home_shoulder + n * self.step_shoulder

    def elbow_deg(self, n):
        # A positive M3 count lowers theta3.
        return self.home_elbow - n * self.step_elbow

    def forearm_at(self, n2, n3):
        t2 = self.shoulder_deg(n2)
        return t2 - self.elbow_deg(n3)

    def wrist_steps(self, c, n2, n3):
        fa0 = self.forearm_at(c[SHOULDER], c[ELBOW])
        return half_up((self.forearm_at(n2, n3) - fa0) / self.step_wrist)

    def joints(self, shoulder, elbow):
        """The step command of `joints shoulder=S elbow=E` from home."""
        c = [0] * MOTORS
        n2 = half_away((shoulder - self.home_shoulder) / self.step_shoulder)
        n3 = half_away(-(elbow - self.home_elbow) / self.step_elbow)
        w = self.wrist_steps(c, n2, n3)
        s = [0] * MOTORS
        s[SHOULDER], s[ELBOW] = n2, n3
        s[WRIST_A], s[WRIST_B] = self.dir_a * w, self.dir_b * -w
        return s

    def trig(self, t2, t3, s2, c2):
        f = radians(t2 - t3)
        sf, cf = math.sin(f), math.cos(f)
        x = self.l2 * c2 + self.l3 * cf
        z = self.l2 * s2 + self.l3 * sf
        return (t2, t3, sf, cf, s2 * cf - c2 * sf, x, z)

    def line(self, c, horizontal, at, d, count):
        """The step commands of a line of `count` increments of `d` mm from
        counters `c`, the held coordinate at `at`."""
        c = list(c)
        t2 = self.shoulder_deg(c[SHOULDER])
        r = radians(t2)
        now = self.trig(t2, self.elbow_deg(c[ELBOW]), math.sin(r), math.cos(r))
        out = []
        for _ in range(count):
            t2, t3, sf, cf, s3, _, _ = now
            if t3 < self.min_elbow:
                raise ValueError("the arm is nearly straight")
            lead = cf if horizontal else sf
            if abs(lead) < self.min_forearm_sin:
                raise ValueError("the forearm cannot go on along the line")
            dt2 = -lead * d / (self.l2 * s3)
            k2 = half_up(degrees(dt2) / self.step_shoulder)
            n2 = c[SHOULDER] + k2
            t2n = self.shoulder_deg(n2)
            r = radians(t2n)
            s2, c2 = math.sin(r), math.cos(r)
            if horizontal:
                v = (at - self.l2 * s2) / self.l3
                if not -1.0 <= v <= 1.0:
                    raise ValueError("out of reach")
                a = math.asin(v)
                fa = a if cf >= 0.0 else math.pi - a
            else:
                v = (at - self.l2 * c2) / self.l3
                if not -1.0 <= v <= 1.0:
                    raise ValueError("out of reach")
                a = math.acos(v)
                fa = -a if sf <= 0.0 else a
            t3_target = t2n - degrees(fa)
            k3 = half_up((t3_target - t3) / self.step_elbow)
            s = [0] * MOTORS
            s[SHOULDER], s[ELBOW] = k2, -k3
            w = self.wrist_steps(c, n2, c[ELBOW] - k3)
            s[WRIST_A], s[WRIST_B] = self.dir_a * w, self.dir_b * -w
            if k2 == 0 and k3 == 0:
                raise ValueError("no progress: take larger increments")
            c = [a + b for a, b in zip(c, s)]
            t3n = self.elbow_deg(c[ELBOW])
            if t3n < self.min_elbow:
                raise ValueError("the arm is nearly straight")
            for v, (lo, hi) in ((t2n, self.lim_shoulder), (t3n, self.lim_elbow)):
                if not lo <= v <= hi:
                    raise ValueError("a joint limit")
            pitch = (self.dir_a * c[WRIST_A] - self.dir_b * c[WRIST_B]) / 2.0 * self.step_wrist
            if not self.lim_wrist[0] <= pitch <= self.lim_wrist[1]:
                raise ValueError("the wrist's limit")
            now = self.trig(t2n, t3n, s2, c2)
            out.append(s)
        return out


# The figures' moves (scripts/figure7.arm, scripts/figure9.arm): the joint
# move to the start, then the line (horizontal?, held coordinate, mm a step).
FIGURES = {
    "fig7": ((41.0, 111.32), (True, -10.0, 0.5)),
    "fig9": ((41.92, 89.48), (False, 250.0, -0.5)),
}


def plan(arm, fig, n, d=None):
    (shoulder, elbow), (horizontal, at, step) = FIGURES[fig]
    start = arm.joints(shoulder, elbow)
    return [start] + arm.line(start, horizontal, at, d if d is not None else step, n)


def main(argv):
    profile = Path(__file__).resolve().parents[2] / "profiles" / "rm101.toml"
    arm = Planar(profile)
    fig, n = argv[1], int(argv[2])
    d = float(argv[argv.index("--d") + 1]) if "--d" in argv else None
    if "--repeat" in argv:
        for _ in range(int(argv[argv.index("--repeat") + 1])):
            plan(arm, fig, n, d)
        return
    if "--time" in argv:
        k = int(argv[argv.index("--time") + 1])
        t = time.perf_counter()
        for _ in range(k):
            plan(arm, fig, n, d)
        s = time.perf_counter() - t
        print(f"{fig}: {k} x {n} increments in {s:.3f} s: {k * n / s / 1e6:.3f} M increments/s")
        return
    for s in plan(arm, fig, n, d):
        print(",".join(str(v) for v in s))


if __name__ == "__main__":
    main(sys.argv)
