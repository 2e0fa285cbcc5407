//! Analysis of a sweep's angle→distance profile (docs/method.md §6):
//! the nearest reading, the edges of the object it belongs to (where the
//! profile jumps away or loses its echo), the paper's centre (the mean of the
//! two edges), and our estimate of the object's direction, near face, width
//! and shape, fitted to the whole profile with the sensor's model (the fan of
//! the profile's half-angle, the nearest surface in it; the same model the
//! simulator uses, `world::geometry`). Both shapes are upright and symmetric
//! about their bearing: a flat face toward the waist axis, or a cylinder.

use super::results::{Ranging, SweepFit, SweepResult};
use crate::world::geometry::{Cone, Footprint, Solid};

/// A reading farther than this beyond its neighbour ends the object, mm.
pub const EDGE_JUMP_MM: f64 = 25.0;

/// What the analysis knows of the ultrasonic sensor (from the profile and
/// the host's assumed temperature).
#[derive(Debug, Clone, Copy)]
pub struct SonarModel {
    /// The sensor's distance ahead of the waist axis, mm.
    pub forward_mm: f64,
    pub half_angle_deg: f64,
    /// One echo count in mm: the readings' quantisation.
    pub resolution_mm: f64,
}

/// Object shapes the fit tells apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Flat,
    Round,
}

/// The fitted object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub shape: Shape,
    /// Bearing of the object's centre, degrees.
    pub direction: f64,
    /// Waist axis to the nearest point of the near face, mm.
    pub distance: f64,
    /// Across the bearing, mm.
    pub width: f64,
    /// Both edges were bracketed by readings without the object.
    pub complete: bool,
}

/// One sweep reading: waist angle (radians) and sensor range (mm).
#[derive(Debug, Clone, Copy)]
struct Reading {
    angle: f64,
    range: f64,
    cos: f64,
    sin: f64,
}

/// One edge ray of the fan: the sensor's place (sx, sy), the ray's
/// direction (rx, ry), and which side of it is clear (+1 left, -1 right).
#[derive(Debug, Clone, Copy)]
struct Edge {
    sx: f64,
    sy: f64,
    rx: f64,
    ry: f64,
    sign: f64,
}

impl Edge {
    /// [`Fitter::gap`] of a solid against this ray.
    fn gap(&self, s: &Solid) -> f64 {
        let Edge {
            sx,
            sy,
            rx,
            ry,
            sign,
        } = *self;
        let cross = |px: f64, py: f64| rx * (py - sy) - ry * (px - sx);
        match s.footprint {
            Footprint::Circle { centre, radius } => {
                sign * cross(centre * s.cos, centre * s.sin) - radius
            }
            Footprint::Rect { .. } | Footprint::Turned { .. } => s
                .corners()
                .into_iter()
                .flatten()
                .map(|(x, y)| sign * cross(x, y))
                .fold(f64::INFINITY, f64::min),
        }
    }
}

struct Fitter<'a> {
    model: &'a SonarModel,
    cone: Cone,
    readings: &'a [Reading],
    /// Edge brackets: the mid-angle between the last reading without the
    /// object and the first with it (radians), left and right.
    left: Option<f64>,
    right: Option<f64>,
    /// Half the angle between neighbouring readings (radians).
    half_step: f64,
}

impl Fitter<'_> {
    fn solid(shape: Shape, dir: f64, d: f64, size: f64) -> Solid {
        let half = (size / 2.0).max(0.5);
        let fp = match shape {
            Shape::Flat => Footprint::Rect {
                near: d,
                far: d + size.max(1.0),
                half_width: half,
            },
            Shape::Round => Footprint::Circle {
                centre: d + half,
                radius: half,
            },
        };
        Solid::new("", fp, dir.to_degrees(), 0.0, f64::INFINITY)
    }

    fn range(&self, s: &Solid, r: &Reading) -> Option<f64> {
        s.echo(r.cos, r.sin, self.model.forward_mm, &self.cone)
    }

    /// Signed clearance between the object and the fan at waist angle `angle`
    /// on one side: positive when the fan's edge ray misses it, mm.
    fn gap(&self, s: &Solid, angle: f64, left_edge: bool) -> f64 {
        self.edge(angle, left_edge).gap(s)
    }

    /// The fan's edge ray at waist angle `angle` on one side, for
    /// [`Fitter::gap`]: its trigonometry once for every solid measured
    /// against it (the bisection of `size_from_edges` asks it 40 times).
    fn edge(&self, angle: f64, left_edge: bool) -> Edge {
        let a = self.model.half_angle_deg.to_radians();
        let fwd = self.model.forward_mm;
        // At the left edge the object lies right of the fan's right ray.
        let ray = if left_edge { angle + a } else { angle - a };
        Edge {
            sx: fwd * angle.cos(),
            sy: fwd * angle.sin(),
            rx: ray.cos(),
            ry: ray.sin(),
            sign: if left_edge { 1.0 } else { -1.0 },
        }
    }

    /// The size at which the object's fan just touches it at both bracketed
    /// edges, for a direction and distance.
    fn size_from_edges(&self, shape: Shape, dir: f64, d: f64) -> Option<f64> {
        let mut sizes = vec![];
        for (edge, left) in [(self.left, true), (self.right, false)] {
            let Some(e) = edge else { continue };
            let edge = self.edge(e, left);
            let g = |size: f64| edge.gap(&Self::solid(shape, dir, d, size));
            let (mut lo, mut hi) = (0.5, 600.0);
            if g(lo) <= 0.0 || g(hi) > 0.0 {
                continue;
            }
            for _ in 0..40 {
                let mid = (lo + hi) / 2.0;
                if g(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            sizes.push((lo + hi) / 2.0);
        }
        (!sizes.is_empty()).then(|| sizes.iter().sum::<f64>() / sizes.len() as f64)
    }

    /// Residuals of a hypothesis, each in units of its own uncertainty: the
    /// readings (quantisation) and the two edge brackets (half a step).
    fn residuals(&self, shape: Shape, p: [f64; 3], out: &mut Vec<f64>) {
        out.clear();
        let s = Self::solid(shape, p[0], p[1], p[2]);
        let sigma_q = self.model.resolution_mm / 12f64.sqrt();
        for r in self.readings {
            let res = match self.range(&s, r) {
                Some(m) => (r.range - m) / sigma_q,
                // The hypothesis does not see the object where the sensor did.
                None => 10.0 + self.gap(&s, r.angle, r.angle < p[0]).max(0.0) / sigma_q,
            };
            out.push(res);
        }
        let reach = p[1] - self.model.forward_mm;
        let sigma_e = reach.max(10.0) * self.half_step / 3f64.sqrt();
        for (edge, left) in [(self.left, true), (self.right, false)] {
            if let Some(e) = edge {
                out.push(self.gap(&s, e, left) / sigma_e);
            }
        }
    }

    fn cost(&self, shape: Shape, p: [f64; 3], buf: &mut Vec<f64>) -> f64 {
        self.residuals(shape, p, buf);
        buf.iter().map(|r| r * r).sum()
    }

    /// Levenberg–Marquardt over (direction, distance, size) from a start.
    fn refine(&self, shape: Shape, mut p: [f64; 3]) -> ([f64; 3], f64) {
        let h = [1e-5, 0.01, 0.01];
        let mut buf = Vec::with_capacity(self.readings.len() + 2);
        let mut plus = Vec::with_capacity(self.readings.len() + 2);
        let mut cost = self.cost(shape, p, &mut buf);
        let mut lambda = 1e-2;
        for _ in 0..12 {
            self.residuals(shape, p, &mut buf);
            let n = buf.len();
            let mut jac = vec![[0.0f64; 3]; n];
            for k in 0..3 {
                let mut q = p;
                q[k] += h[k];
                self.residuals(shape, q, &mut plus);
                for i in 0..n {
                    jac[i][k] = (plus[i] - buf[i]) / h[k];
                }
            }
            let mut a = nalgebra::Matrix3::<f64>::zeros();
            let mut g = nalgebra::Vector3::<f64>::zeros();
            for i in 0..n {
                for r in 0..3 {
                    g[r] += jac[i][r] * buf[i];
                    for c in 0..3 {
                        a[(r, c)] += jac[i][r] * jac[i][c];
                    }
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut m = a;
                for k in 0..3 {
                    m[(k, k)] += lambda * a[(k, k)].max(1e-9);
                }
                let Some(step) = m.lu().solve(&(-g)) else {
                    lambda *= 10.0;
                    continue;
                };
                let q = [
                    p[0] + step[0],
                    p[1] + step[1],
                    (p[2] + step[2]).clamp(1.0, 400.0),
                ];
                let c = self.cost(shape, q, &mut plus);
                if c < cost {
                    // Converged when the cost stops falling by a thousandth.
                    let small = (cost - c) < 1e-3 * cost.max(1.0);
                    p = q;
                    cost = c;
                    lambda = (lambda / 3.0).max(1e-7);
                    improved = !small;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        (p, cost)
    }

    /// Fit both shapes; keep the one that explains the profile better.
    fn fit(&self, centre: f64) -> Estimate {
        let nearest = self
            .readings
            .iter()
            .map(|r| r.range)
            .fold(f64::INFINITY, f64::min);
        let d0 = nearest + self.model.forward_mm;
        let mut best: Option<(Shape, [f64; 3], f64)> = None;
        for shape in [Shape::Flat, Shape::Round] {
            let size = self.size_from_edges(shape, centre, d0).unwrap_or(30.0);
            let (p, cost) = self.refine(shape, [centre, d0, size]);
            // A flat face is the simpler answer: a round one must fit clearly better.
            let better = match &best {
                None => true,
                Some((_, _, c)) => cost < 0.5 * c,
            };
            if better {
                best = Some((shape, p, cost));
            }
        }
        let (shape, p, _) = best.unwrap_or((Shape::Flat, [centre, d0, 0.0], 0.0));
        Estimate {
            shape,
            direction: p[0].to_degrees(),
            distance: p[1],
            width: p[2],
            complete: self.left.is_some() && self.right.is_some(),
        }
    }
}

/// Fit the object whose readings are `pts[lo..=hi]` (sorted by angle).
fn estimate(pts: &[(f64, Option<f64>)], lo: usize, hi: usize, model: &SonarModel) -> Estimate {
    let readings: Vec<Reading> = pts[lo..=hi]
        .iter()
        .filter_map(|(a, d)| {
            let (sin, cos) = a.to_radians().sin_cos();
            d.map(|d| Reading {
                angle: a.to_radians(),
                range: d - model.forward_mm,
                cos,
                sin,
            })
        })
        .collect();
    let mid = |i: usize, j: usize| ((pts[i].0 + pts[j].0) / 2.0).to_radians();
    let left = (lo > 0).then(|| mid(lo - 1, lo));
    let right = (hi + 1 < pts.len()).then(|| mid(hi, hi + 1));
    let steps: Vec<f64> = pts.windows(2).map(|w| (w[1].0 - w[0].0).abs()).collect();
    let step = steps.iter().copied().fold(0.0, f64::max).to_radians();
    let centre = match (left, right) {
        (Some(l), Some(r)) => (l + r) / 2.0,
        _ => ((pts[lo].0 + pts[hi].0) / 2.0).to_radians(),
    };
    let f = Fitter {
        model,
        cone: Cone::new(model.half_angle_deg),
        readings: &readings,
        left,
        right,
        half_step: step / 2.0,
    };
    f.fit(centre)
}

impl SonarModel {
    /// The model of a profile's sensor, at an assumed air temperature.
    pub fn new(profile: &crate::profile::Profile, temperature_c: f64) -> SonarModel {
        let k = profile.sonar.sound_factor(temperature_c);
        SonarModel {
            forward_mm: profile.geometry.sonar_forward_mm,
            half_angle_deg: profile.geometry.sonar_half_angle_deg,
            resolution_mm: profile.sonar.slope_mm * k,
        }
    }
}

/// Analyse the readings of a sweep, for the built-in RM-101's sensor at its
/// calibration temperature.
pub fn analyse(readings: Vec<Ranging>) -> SweepResult {
    let p = crate::profile::Profile::rm101();
    let t = p.sonar.calibrated_at_c;
    analyse_with(readings, &SonarModel::new(&p, t))
}

/// Analyse the readings of a sweep (in the order they were taken).
pub fn analyse_with(readings: Vec<Ranging>, model: &SonarModel) -> SweepResult {
    let mut pts: Vec<(f64, Option<f64>)> = readings
        .iter()
        .map(|r| (r.direction, r.distance()))
        .collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let nearest = pts
        .iter()
        .enumerate()
        .filter_map(|(i, (_, d))| d.map(|d| (i, d)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some((ni, nd)) = nearest else {
        return SweepResult {
            profile: readings,
            fit: None,
        };
    };
    // Grow the run of readings around the nearest while the profile stays continuous.
    let cont = |a: Option<f64>, b: Option<f64>| match (a, b) {
        (Some(a), Some(b)) => (a - b).abs() <= EDGE_JUMP_MM,
        _ => false,
    };
    let (mut lo, mut hi) = (ni, ni);
    while lo > 0 && cont(pts[lo - 1].1, pts[lo].1) {
        lo -= 1;
    }
    while hi + 1 < pts.len() && cont(pts[hi + 1].1, pts[hi].1) {
        hi += 1;
    }
    let (left, right) = (pts[lo].0, pts[hi].0);
    let estimate = estimate(&pts, lo, hi, model);
    SweepResult {
        profile: readings,
        fit: Some(SweepFit {
            nearest_direction: pts[ni].0,
            nearest_distance: nd,
            left_edge: left,
            right_edge: right,
            centre: (left + right) / 2.0,
            readings: hi - lo + 1,
            estimate,
        }),
    }
}
