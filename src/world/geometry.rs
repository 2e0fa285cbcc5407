//! The simulated world's geometry: where the hand, fingers, light beams,
//! touch switches and ultrasonic sensor are at a pose, and what they meet.
//!
//! Frames (all mm): the floor plane has the waist axis at its origin, x ahead
//! at waist angle 0 and y to the robot's right, so a bearing φ is the unit
//! vector (cos φ, sin φ), clockwise seen from above. An object's own frame has
//! u along its bearing and w across it (positive to the right). The hand's
//! frame has `a` along the waist's bearing from the waist axis and `v` across
//! it. Heights are above the floor. Objects are upright prisms from the floor
//! to their top (a pedestal has the object's footprint). docs/worlds.md
//! states the sensor and collision model; the profile's `[geometry]` gives
//! its sizes.
//!
//! This is the plane model: the hand in the waist's vertical plane, its
//! parts as bands along the bearing and in height, closing across the
//! plane. It describes a hand that is pitched but not rolled; any other
//! hand goes to the model in space, [`super::hand3d`] ([`HandAt`] chooses).

use super::hand3d::HandAt;
use crate::kinematics::{Arm, Hand, Steps};
use crate::machine::Sensors;
use crate::profile::Geometry;

/// A finger's face counts as touching within this of a surface, mm.
pub const TOUCH_MM: f64 = 0.05;

/// [`Solids::steady`]'s slack for rounding, mm: far more than a band's,
/// a span's or a pose's (about 1e-12 of hundreds of mm).
const STEADY_MM: f64 = 1e-6;

/// An object's footprint in its own frame (u along its bearing, w across).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Footprint {
    /// `near ≤ u ≤ far`, `|w| ≤ half_width`: a box facing the waist axis.
    Rect {
        near: f64,
        far: f64,
        half_width: f64,
    },
    /// A circle centred at u = `centre`, w = 0.
    Circle { centre: f64, radius: f64 },
    /// A box centred at u = `centre`, w = 0, turned about its upright centre
    /// line: its depth axis (half `half_depth` long) is the bearing turned by
    /// the angle whose cos and sin these are (positive to the right), its
    /// width axis (half `half_width`) across that.
    Turned {
        centre: f64,
        half_depth: f64,
        half_width: f64,
        cos: f64,
        sin: f64,
    },
}

impl Footprint {
    /// A turned box's corners in its solid's frame (u, w), in order round it.
    pub fn turned_corners(centre: f64, hd: f64, hw: f64, cos: f64, sin: f64) -> [(f64, f64); 4] {
        let at = |p: f64, q: f64| (centre + p * cos - q * sin, p * sin + q * cos);
        [at(-hd, -hw), at(-hd, hw), at(hd, hw), at(hd, -hw)]
    }
}

/// One solid of the world, ready for queries.
#[derive(Debug, Clone, PartialEq)]
pub struct Solid {
    pub name: String,
    pub footprint: Footprint,
    /// The bearing's unit vector (cos φ, sin φ).
    pub cos: f64,
    pub sin: f64,
    /// The pedestal's top (the object's own bottom) and the object's top.
    pub platform: f64,
    pub top: f64,
    /// Bounding circle in the floor plane.
    bx: f64,
    by: f64,
    br: f64,
}

/// A lateral interval `[lo, hi]` in the hand frame.
/// A range of values along one coordinate (not a source span).
type Interval = (f64, f64);

impl Solid {
    /// A rectangle's four corners in the floor plane (x along the waist's
    /// zero bearing); `None` for a circle.
    pub fn corners(&self) -> Option<[(f64, f64); 4]> {
        let at = |u: f64, w: f64| (u * self.cos - w * self.sin, u * self.sin + w * self.cos);
        match self.footprint {
            Footprint::Rect {
                near,
                far,
                half_width,
            } => Some([
                at(near, -half_width),
                at(near, half_width),
                at(far, -half_width),
                at(far, half_width),
            ]),
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => Some(
                Footprint::turned_corners(centre, half_depth, half_width, cos, sin)
                    .map(|(u, w)| at(u, w)),
            ),
            Footprint::Circle { .. } => None,
        }
    }

    /// The distance from the waist axis to the footprint's nearest point.
    pub fn nearest_to_waist(&self) -> f64 {
        match self.footprint {
            Footprint::Rect {
                near, half_width, ..
            } => near.max(0.0).hypot(0.0f64.clamp(-half_width, half_width)),
            Footprint::Circle { centre, radius } => (centre.abs() - radius).max(0.0),
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => {
                // The waist axis in the box's own frame, clamped to the box.
                let (p, q) = (-centre * cos, centre * sin);
                let (dp, dq) = (
                    p.clamp(-half_depth, half_depth) - p,
                    q.clamp(-half_width, half_width) - q,
                );
                dp.hypot(dq)
            }
        }
    }

    /// The footprint's bounding circle in the floor plane: centre and radius.
    pub(super) fn bounds(&self) -> (f64, f64, f64) {
        (self.bx, self.by, self.br)
    }

    pub fn new(
        name: &str,
        footprint: Footprint,
        bearing_deg: f64,
        platform: f64,
        top: f64,
    ) -> Solid {
        let (sin, cos) = bearing_deg.to_radians().sin_cos();
        let (mid, br) = match footprint {
            Footprint::Rect {
                near,
                far,
                half_width,
            } => ((near + far) / 2.0, ((far - near) / 2.0).hypot(half_width)),
            Footprint::Circle { centre, radius } => (centre, radius),
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                ..
            } => (centre, half_depth.hypot(half_width)),
        };
        Solid {
            name: name.to_string(),
            footprint,
            cos,
            sin,
            platform,
            top,
            bx: mid * cos,
            by: mid * sin,
            br,
        }
    }

    /// (cos ε, sin ε) of ε = the hand's bearing minus the object's.
    #[inline]
    fn relative(&self, ct: f64, st: f64) -> (f64, f64) {
        (ct * self.cos + st * self.sin, st * self.cos - ct * self.sin)
    }

    /// The footprint in the frame of a hand whose bearing relative to the
    /// solid is (ce, se): a circle's centre, or a quadrilateral's corners
    /// in order round it. The plain span and the fast path's [`Local`] both
    /// start from it.
    fn in_hand(&self, ce: f64, se: f64) -> InHand {
        let to_hand = |(u, w): (f64, f64)| (u * ce + w * se, -u * se + w * ce);
        match self.footprint {
            Footprint::Circle { centre, radius } => InHand::Circle {
                ca: centre * ce,
                cv: -centre * se,
                radius,
            },
            Footprint::Rect {
                near,
                far,
                half_width,
            } => InHand::Quad(
                [
                    (near, -half_width),
                    (near, half_width),
                    (far, half_width),
                    (far, -half_width),
                ]
                .map(to_hand),
            ),
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => InHand::Quad(
                Footprint::turned_corners(centre, half_depth, half_width, cos, sin).map(to_hand),
            ),
        }
    }

    /// The lateral extent, in the hand frame, of the footprint's part whose
    /// `a` lies in `[a1, a2]`; `None` if no part does.
    pub fn span(&self, ce: f64, se: f64, a1: f64, a2: f64) -> Option<Interval> {
        match self.in_hand(ce, se) {
            InHand::Circle { ca, cv, radius } => circle_span(ca, cv, radius, a1, a2),
            InHand::Quad(c) => polygon_span(&c, a1, a2),
        }
    }

    /// The solid in the frame of a hand whose bearing relative to it is
    /// (ce, se): what [`Solid::span`] computes of it before it looks at the
    /// band, worked out once for all of a pose's spans, with the range of
    /// `a` the footprint covers for the broad phase.
    pub fn local(&self, ce: f64, se: f64) -> Local {
        match self.in_hand(ce, se) {
            InHand::Circle { ca, cv, radius } => Local::Circle { ca, cv, radius },
            InHand::Quad(c) => Local::quad(c),
        }
    }

    /// Distance from a sensor `fwd` ahead of the waist axis on bearing
    /// (ct, st) to the nearest point of the footprint inside the fan of
    /// half-angle α (given as cos α and the two edge rays' directions
    /// relative to the axis).
    pub fn echo(&self, ct: f64, st: f64, fwd: f64, cone: &Cone) -> Option<f64> {
        let (ce, se) = self.relative(ct, st);
        // The sensor and the axis in the object's frame.
        let (su, sw) = (fwd * ce, fwd * se);
        let axis = (ce, se);
        let in_cone = |du: f64, dw: f64, d: f64| du * axis.0 + dw * axis.1 >= d * cone.cos_half;
        let nearest = match self.footprint {
            Footprint::Rect {
                near,
                far,
                half_width,
            } => {
                let (pu, pw) = (su.clamp(near, far), sw.clamp(-half_width, half_width));
                let (du, dw) = (pu - su, pw - sw);
                let d = du.hypot(dw);
                if d == 0.0 {
                    return Some(0.0);
                }
                in_cone(du, dw, d).then_some(d)
            }
            Footprint::Circle { centre, radius } => {
                let (du, dw) = (centre - su, -sw);
                let dc = du.hypot(dw);
                if dc <= radius {
                    return Some(0.0);
                }
                in_cone(du, dw, dc).then_some(dc - radius)
            }
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => {
                // The sensor in the box's own frame, clamped to the box.
                let (ou, ow) = (su - centre, sw);
                let (p, q) = (ou * cos + ow * sin, -ou * sin + ow * cos);
                let (dp, dq) = (
                    p.clamp(-half_depth, half_depth) - p,
                    q.clamp(-half_width, half_width) - q,
                );
                let d = dp.hypot(dq);
                if d == 0.0 {
                    return Some(0.0);
                }
                let (du, dw) = (dp * cos - dq * sin, dp * sin + dq * cos);
                in_cone(du, dw, d).then_some(d)
            }
        };
        if nearest.is_some() {
            return nearest;
        }
        // Otherwise the nearest point of the part inside the fan lies on one of its edges.
        let mut best: Option<f64> = None;
        for (rc, rs) in [cone.left, cone.right] {
            // Rotate the edge ray from the axis frame into the object frame.
            let r = (ce * rc - se * rs, se * rc + ce * rs);
            if let Some(t) = self.ray_entry(su, sw, r.0, r.1) {
                best = Some(best.map_or(t, |b: f64| b.min(t)));
            }
        }
        best
    }

    /// Where a ray from (su, sw) along the unit (ru, rw) first enters the footprint.
    pub fn ray_entry(&self, su: f64, sw: f64, ru: f64, rw: f64) -> Option<f64> {
        match self.footprint {
            Footprint::Rect {
                near,
                far,
                half_width,
            } => {
                let mut t0 = f64::NEG_INFINITY;
                let mut t1 = f64::INFINITY;
                for (s, r, lo, hi) in [(su, ru, near, far), (sw, rw, -half_width, half_width)] {
                    if r.abs() < 1e-15 {
                        if s < lo || s > hi {
                            return None;
                        }
                    } else {
                        let (a, b) = ((lo - s) / r, (hi - s) / r);
                        let (a, b) = if a <= b { (a, b) } else { (b, a) };
                        t0 = t0.max(a);
                        t1 = t1.min(b);
                    }
                }
                (t0 <= t1 && t1 >= 0.0).then_some(t0.max(0.0))
            }
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => {
                // The ray in the box's own frame, against the box unturned.
                let own = |u: f64, w: f64| (u * cos + w * sin, -u * sin + w * cos);
                let (p, q) = own(su - centre, sw);
                let (rp, rq) = own(ru, rw);
                let unturned = Footprint::Rect {
                    near: -half_depth,
                    far: half_depth,
                    half_width,
                };
                Solid::new("", unturned, 0.0, 0.0, 0.0).ray_entry(p, q, rp, rq)
            }
            Footprint::Circle { centre, radius } => {
                let (ou, ow) = (su - centre, sw);
                let b = ru * ou + rw * ow;
                let c = ou * ou + ow * ow - radius * radius;
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let q = disc.sqrt();
                if -b + q < 0.0 {
                    return None;
                }
                Some((-b - q).max(0.0))
            }
        }
    }
}

/// A footprint in a hand's frame ([`Solid::in_hand`]).
enum InHand {
    Circle { ca: f64, cv: f64, radius: f64 },
    Quad([(f64, f64); 4]),
}

/// A solid in a hand's frame ([`Solid::local`]): its spans are
/// [`Solid::span`]'s, the same arithmetic on the same numbers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Local {
    /// A circle's centre (along, across) and radius.
    Circle { ca: f64, cv: f64, radius: f64 },
    /// A quadrilateral's corners in order round it, and the range of `a`
    /// outside which a band certainly misses it (its corners' range grown
    /// by far more than rounding).
    Quad {
        c: [(f64, f64); 4],
        below: f64,
        above: f64,
    },
}

impl Local {
    fn quad(c: [(f64, f64); 4]) -> Local {
        let (lo, hi) = c
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p.0), hi.max(p.0))
            });
        // A band this far past every corner meets no edge in
        // `polygon_span` whatever the rounding (its ts fall outside 0…1
        // by more than an ulp): 1e-6 mm, and 1e-9 of the corners' size.
        let margin = 1e-6 + 1e-9 * lo.abs().max(hi.abs());
        // A corner not a number (which `min` would pass over): no broad phase.
        let (lo, hi) = if c.iter().any(|p| p.0.is_nan()) {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (lo, hi)
        };
        Local::Quad {
            c,
            below: lo - margin,
            above: hi + margin,
        }
    }

    /// [`Solid::span`] of the solid this was made of, at its (ce, se).
    #[inline]
    pub fn span(&self, a1: f64, a2: f64) -> Option<Interval> {
        match *self {
            Local::Circle { ca, cv, radius } => circle_span(ca, cv, radius, a1, a2),
            // The broad phase: a band wholly before or past the corners
            // (either end first: `polygon_span` reads a band either way).
            Local::Quad { below, above, .. }
                if (a1 < below && a2 < below) || (a1 > above && a2 > above) =>
            {
                None
            }
            Local::Quad { ref c, .. } => polygon_span(c, a1, a2),
        }
    }
}

/// The lateral extent of a convex quadrilateral's part whose `a` lies in
/// `[a1, a2]` (its corners in the hand frame, in order round it).
#[inline]
fn polygon_span(c: &[(f64, f64); 4], a1: f64, a2: f64) -> Option<Interval> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for i in 0..4 {
        let (p, q) = (c[i], c[(i + 1) % 4]);
        let da = q.0 - p.0;
        let (t0, t1) = if da.abs() < 1e-12 {
            if p.0 < a1 || p.0 > a2 {
                continue;
            }
            (0.0, 1.0)
        } else {
            let (x, y) = ((a1 - p.0) / da, (a2 - p.0) / da);
            let (x, y) = if x <= y { (x, y) } else { (y, x) };
            (x.max(0.0), y.min(1.0))
        };
        if t0 > t1 {
            continue;
        }
        for t in [t0, t1] {
            let v = p.1 + t * (q.1 - p.1);
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

/// The ultrasonic fan: cos of its half-angle, and its two edge rays as
/// (cos, sin) of ∓α relative to its axis.
#[derive(Debug, Clone, Copy)]
pub struct Cone {
    pub cos_half: f64,
    pub left: (f64, f64),
    pub right: (f64, f64),
}

impl Cone {
    pub fn new(half_angle_deg: f64) -> Cone {
        let (s, c) = half_angle_deg.to_radians().sin_cos();
        Cone {
            cos_half: c,
            left: (c, -s),
            right: (c, s),
        }
    }
}

/// Where the parts of the hand are at a pose, in the hand frame.
struct Parts {
    /// Along the bearing and in height: the palm, the fingers, the touch pads.
    palm: ((f64, f64), (f64, f64)),
    fingers: ((f64, f64), (f64, f64)),
    pads: ((f64, f64), (f64, f64)),
    /// The upper and lower beam: distance along the bearing and height.
    upper: (f64, f64),
    lower: (f64, f64),
    /// Half the palm's width, and the hand's half height (palm or fingers).
    palm_half: f64,
    height: f64,
}

fn parts(hand: &Hand, geo: &Geometry, open: f64) -> Parts {
    let pad = geo.finger_reach_mm + hand.shift;
    let half_len = geo.finger_length_mm / 2.0;
    Parts {
        palm: hand.band(0.0, geo.palm_length_mm, geo.palm_half_height_mm),
        fingers: hand.band(
            geo.palm_length_mm,
            pad + half_len,
            geo.finger_half_height_mm,
        ),
        pads: hand.band(pad - half_len, pad + half_len, geo.finger_half_height_mm),
        upper: hand.point(pad, geo.upper_beam_mm),
        lower: hand.point(pad, -geo.lower_beam_mm),
        palm_half: open / 2.0 + geo.finger_thickness_mm,
        height: geo.palm_half_height_mm.max(geo.finger_half_height_mm),
    }
}

/// The part of the hand a solid stops: the palm, or the fingers (which
/// [`Solids::fit`] names).
#[derive(Debug, Clone, Copy)]
enum Part {
    Palm,
    Fingers(&'static str),
}

/// The plane model's hand at one pose with what every solid's tests read
/// of it worked out once: its parts, its lowest point and the broad
/// phase's circle round it ([`Solids::far_from`]'s, the same numbers).
struct Posed<'a> {
    hand: Hand,
    p: Parts,
    geo: &'a Geometry,
    low: f64,
    /// The circle's centre in the floor plane and its radius (less the solid's).
    hx: f64,
    hy: f64,
    hr: f64,
}

impl<'a> Posed<'a> {
    fn new(hand: &Hand, arm: &'a Arm) -> Posed<'a> {
        let geo = &arm.profile.geometry;
        let p = parts(hand, geo, arm.gripper().open_mm);
        let reach = geo.finger_reach_mm + hand.shift + geo.finger_length_mm / 2.0;
        let (r1, dz) = (reach * hand.cp, p.height * hand.sp.abs());
        let (lo, hi) = (r1.min(0.0) - dz, r1.max(0.0) + dz);
        let mid = hand.x + (lo + hi) / 2.0;
        Posed {
            hand: *hand,
            low: p.fingers.1.0.min(p.palm.1.0),
            hx: mid * hand.ct,
            hy: mid * hand.st,
            hr: ((hi - lo) / 2.0).hypot(p.palm_half),
            p,
            geo,
        }
    }

    /// [`Solids::far_from`] for this hand.
    #[inline]
    fn far(&self, s: &Solid) -> bool {
        let r = self.hr + s.br + 1.0;
        (self.hx - s.bx).powi(2) + (self.hy - s.by).powi(2) > r * r
    }

    /// [`Solids::floor`] for this hand.
    fn floor(&self) -> Option<&'static str> {
        Solids::floor(&self.p, self.geo.squeeze_mm)
    }
}

/// Length of the overlap of two intervals (negative when apart).
#[inline]
pub(super) fn overlap(a: (f64, f64), b: (f64, f64)) -> f64 {
    a.1.min(b.1) - a.0.max(b.0)
}

/// How a free-standing object sits between the fingers: pushed sideways by
/// `shift` (positive to the right) so that it fits between them, and
/// squeezed by `squeeze` if it is wider than the opening.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Fit {
    pub(super) shift: f64,
    squeeze: f64,
}

/// What one solid does to the hand at a pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Probe {
    pub sensors: Sensors,
    /// Both switches touch it, it lies across the pads and at the pads' height.
    pub held: bool,
}

/// A world's solids, ready for the simulator's queries.
#[derive(Debug, Clone, Default)]
pub struct Solids {
    pub solids: Vec<Solid>,
    /// The last hand radius [`Solids::untouched`] computed, by its three
    /// lengths' bits: an arm's hand is the same at every command.
    radius: std::cell::Cell<([u64; 3], f64)>,
}

/// What a collision `fit` refused says: the part, the solid, and for
/// the gripper how wide the solid is where the fingers meet it (`span`)
/// against their opening `g`. Both hand models word it so.
pub(super) fn refusal(part: &str, name: &str, span: Option<Interval>, g: f64) -> String {
    if part == "gripper" {
        let wide = span.map_or(0.0, |(lo, hi)| hi - lo);
        format!(
            "the gripper would crush `{name}`: it is {wide:.1} mm wide where the fingers meet it, {:.1} mm wider than their opening of {g:.1} mm",
            wide - g
        )
    } else {
        format!("the {part} would run into `{name}`")
    }
}

impl PartialEq for Solids {
    /// The same solids (whatever was remembered).
    fn eq(&self, other: &Solids) -> bool {
        self.solids == other.solids
    }
}

impl Solids {
    /// The fingers' fit (opening `g`) around a solid whose span across
    /// them is `span`, if it lies between them; `Err` names the finger that
    /// would run into it instead. A free object slides at most `max_slide`
    /// across the hand (the plane model: `max_slide_mm`; in space, less as
    /// the closing axis tilts).
    pub(super) fn fit(
        span: Option<Interval>,
        g: f64,
        geo: &Geometry,
        max_slide: f64,
    ) -> Result<Option<Fit>, &'static str> {
        let Some((lo, hi)) = span else {
            return Ok(None);
        };
        let half = g / 2.0;
        let t = geo.finger_thickness_mm;
        let sq = geo.squeeze_mm;
        let mid = (lo + hi) / 2.0;
        if mid.abs() < half {
            // Between the fingers: it slides to fit, or is squeezed.
            let width = hi - lo;
            if width > g {
                let squeeze = (width - g) / 2.0;
                if squeeze > sq || mid.abs() > max_slide {
                    return Err("gripper");
                }
                return Ok(Some(Fit {
                    shift: -mid,
                    squeeze,
                }));
            }
            let shift = if lo < -half {
                -half - lo
            } else if hi > half {
                half - hi
            } else {
                0.0
            };
            if shift.abs() > max_slide {
                return Err(if shift > 0.0 {
                    "left finger"
                } else {
                    "right finger"
                });
            }
            return Ok(Some(Fit {
                shift,
                squeeze: 0.0,
            }));
        }
        // Outside the fingers: it must not reach into either.
        if overlap((lo, hi), (-half - t, -half)) > sq {
            return Err("left finger");
        }
        if overlap((lo, hi), (half, half + t)) > sq {
            return Err("right finger");
        }
        Ok(None)
    }

    /// Quick rejection: the hand's bounding circle misses the solid's. The
    /// hand reaches `reach` along itself and `height` up and down from its
    /// axis: along the bearing, that is from `min(0, reach·cos p) − height·|sin p|`
    /// to `max(0, reach·cos p) + height·|sin p|` ahead of the wrist (a level
    /// hand: 0 to `reach`; one pointing down: ± `height`).
    #[inline]
    fn far_from(s: &Solid, hand: &Hand, reach: f64, half_width: f64, height: f64) -> bool {
        let (r1, dz) = (reach * hand.cp, height * hand.sp.abs());
        let (lo, hi) = (r1.min(0.0) - dz, r1.max(0.0) + dz);
        let mid = hand.x + (lo + hi) / 2.0;
        let (hx, hy) = (mid * hand.ct, mid * hand.st);
        let r = ((hi - lo) / 2.0).hypot(half_width) + s.br + 1.0;
        (hx - s.bx).powi(2) + (hy - s.by).powi(2) > r * r
    }

    /// The sensors and the grasp on one solid, at the bearing (ce, se)
    /// relative to it, whose spans `span` gives (both paths' arithmetic).
    fn probe(
        s: &Solid,
        hand: &Hand,
        p: &Parts,
        geo: &Geometry,
        (ce, se): (f64, f64),
        span: impl Fn(f64, f64) -> Option<Interval>,
    ) -> Probe {
        let mut out = Probe::default();
        let solid_z = (0.0, s.top);
        let fit = if overlap(p.fingers.1, solid_z) > 0.0 {
            Self::fit(
                span(p.fingers.0.0, p.fingers.0.1),
                hand.g,
                geo,
                geo.max_slide_mm,
            )
            .ok()
            .flatten()
        } else {
            None
        };
        let shift = fit.map_or(0.0, |f| f.shift);
        let half = hand.g / 2.0;
        // The beams lie at the same `a` when the hand is level: one span for both.
        let mut last: Option<(u64, Option<Interval>)> = None;
        let mut beam = |(a, z): (f64, f64)| {
            z >= 0.0
                && z <= s.top
                && match last {
                    Some((k, at)) if k == a.to_bits() => at,
                    _ => {
                        let at = span(a, a);
                        last = Some((a.to_bits(), at));
                        at
                    }
                }
                .is_some_and(|(lo, hi)| overlap((lo + shift, hi + shift), (-half, half)) >= 0.0)
        };
        out.sensors.upper_blocked = beam(p.upper);
        out.sensors.lower_blocked = beam(p.lower);
        if overlap(p.pads.1, solid_z) > 0.0
            && let Some((lo, hi)) = span(p.pads.0.0, p.pads.0.1)
        {
            let (lo, hi) = (lo + shift, hi + shift);
            let between = (lo + hi).abs() / 2.0 < half;
            out.sensors.touch_left = between && lo <= -half + TOUCH_MM;
            out.sensors.touch_right = between && hi >= half - TOUCH_MM;
            let pad_mid = (p.pads.0.0 + p.pads.0.1) / 2.0;
            let across = match s.footprint {
                Footprint::Circle { centre, .. } => {
                    (centre * ce - pad_mid).abs() <= geo.finger_length_mm / 2.0
                }
                Footprint::Rect { near, far, .. } => {
                    // The pad's centre, in the object's frame (it moved by `shift`).
                    let u = pad_mid * ce + shift * se;
                    (near..=far).contains(&u)
                }
                Footprint::Turned {
                    centre,
                    half_depth,
                    cos,
                    sin,
                    ..
                } => {
                    // The same point, along the turned box's depth axis.
                    let (u, w) = (pad_mid * ce + shift * se, pad_mid * se - shift * ce);
                    ((u - centre) * cos + w * sin).abs() <= half_depth
                }
            };
            let wrist_z = (p.pads.1.0 + p.pads.1.1) / 2.0;
            out.held = out.sensors.touch_left
                && out.sensors.touch_right
                && across
                && wrist_z >= s.platform
                && wrist_z <= s.top;
        }
        out
    }

    fn each_near<'a>(
        &'a self,
        hand: &'a Hand,
        p: &'a Parts,
        geo: &'a Geometry,
    ) -> impl Iterator<Item = (&'a Solid, Probe)> + 'a {
        let reach = geo.finger_reach_mm + hand.shift + geo.finger_length_mm / 2.0;
        let low = p.fingers.1.0.min(p.palm.1.0);
        self.solids
            .iter()
            .filter(move |s| low <= s.top && !Self::far_from(s, hand, reach, p.palm_half, p.height))
            .map(move |s| {
                let rel = s.relative(hand.ct, hand.st);
                let span = |a1, a2| s.span(rel.0, rel.1, a1, a2);
                (s, Self::probe(s, hand, p, geo, rel, span))
            })
    }

    /// Whether a step command certainly meets nothing, so the simulator need
    /// not look at every motor step: every point of the hand moves less than
    /// a bound `travel` during it (each motor moves monotonically), and the
    /// hand at the start, grown by that bound, is clear of every object and
    /// the floor.
    pub fn untouched(&self, arm: &Arm, start: &Steps, steps: &Steps) -> bool {
        let end = start.apply(steps);
        let geo = &arm.profile.geometry;
        let open = arm.gripper().open_mm;
        let tip = geo.finger_reach_mm + geo.finger_forward_mm + geo.finger_length_mm / 2.0;
        // The farthest point of the hand from the wrist axis: a corner of
        // its hull (the palm and fingers at any opening), whichever way the
        // hand is turned (a pitch about a rolled hand's wrist moves it so far).
        let hand_r = self.hand_radius(
            tip,
            open / 2.0 + geo.finger_thickness_mm,
            geo.palm_half_height_mm.max(geo.finger_half_height_mm),
        );
        let g = arm.gripper();
        let dg = ((end[g.motor] - start[g.motor]) as f64 * g.mm_per_step).abs();
        let travel = arm.kinematics().travel(start, &end, hand_r)
            + dg / 2.0
            + geo.finger_forward_mm * dg / open.max(1e-9)
            + count_wiggle(arm, start, steps, hand_r)
            + geo.squeeze_mm
            + TOUCH_MM;
        let hand = match HandAt::new(arm, start) {
            HandAt::Planar(h) => h,
            HandAt::Spatial(h) => return h.untouched(self, geo, open, travel),
        };
        let p = parts(&hand, geo, open);
        let low = p.fingers.1.0.min(p.palm.1.0) - travel;
        if low < 0.0 {
            return false;
        }
        let (a1, a2) = (p.palm.0.0 - travel, p.fingers.0.1.max(p.pads.0.1) + travel);
        let half = p.palm_half + travel;
        let (a_mid, a_half) = ((a1 + a2) / 2.0, (a2 - a1) / 2.0);
        self.solids.iter().all(|s| {
            if low > s.top {
                return true;
            }
            // Broad phase: the solid's bounding circle, grown by 1 mm for
            // rounding, misses the hand's rectangle (the footprint is convex
            // and inside it, so the exact test below would say clear too).
            let (ca, cv) = (
                s.bx * hand.ct + s.by * hand.st,
                s.by * hand.ct - s.bx * hand.st,
            );
            let (da, dv) = (
                ((ca - a_mid).abs() - a_half).max(0.0),
                (cv.abs() - half).max(0.0),
            );
            if da * da + dv * dv > (s.br + 1.0) * (s.br + 1.0) {
                return true;
            }
            let (ce, se) = s.relative(hand.ct, hand.st);
            match s.span(ce, se, a1, a2) {
                None => true,
                Some(span) => overlap(span, (-half, half)) < 0.0,
            }
        })
    }

    /// What [`Solids::meet`] answers at every pose of a stretch, when it
    /// certainly cannot change over it: `Some(sensors)` says that at every
    /// pose on a path from `from` by `steps` on which each motor moves
    /// monotonically (a stretch of a command's motor steps) the hand runs
    /// into nothing and the sensors are `sensors` (the default unless
    /// `sense`). The caller vouches that the hand is of the plane model,
    /// unrolled, at one bearing all along ([`crate::machine::sim::Sim`]'s
    /// `level`): then the solids stand still in the hand's frame, and
    /// every band end, beam and height moves less than the travel bound
    /// `t` and the fingers' half opening by less than `dh`. Each answer is
    /// then bounded over the stretch from the pose at `from` alone: a
    /// part is clear when its band grown by `t` is (a span grows with its
    /// band), a beam is clear when its swept segment is, and blocked when
    /// the chords at both ends of its sweep cross the opening (a convex
    /// footprint's chord between them holds their mix). `None` when
    /// anything may change, or the bounds cannot tell; the answers are the
    /// exact path's (`tests::steady_answers_are_every_steps`).
    pub fn steady(&self, arm: &Arm, from: &Steps, steps: &Steps, sense: bool) -> Option<Sensors> {
        let HandAt::Planar(hand) = HandAt::new(arm, from) else {
            return None;
        };
        let end = from.apply(steps);
        let geo = &arm.profile.geometry;
        let g = arm.gripper();
        let open = g.open_mm;
        let tip = geo.finger_reach_mm + geo.finger_forward_mm + geo.finger_length_mm / 2.0;
        let hand_r = self.hand_radius(
            tip,
            open / 2.0 + geo.finger_thickness_mm,
            geo.palm_half_height_mm.max(geo.finger_half_height_mm),
        );
        let dg = ((end[g.motor] - from[g.motor]) as f64 * g.mm_per_step).abs();
        let m = STEADY_MM;
        // Any point of the hand (the fingers as they close included).
        let t = arm.kinematics().travel(from, &end, hand_r)
            + dg / 2.0
            + geo.finger_forward_mm * dg / open.max(1e-9)
            + count_wiggle(arm, from, steps, hand_r)
            + m;
        let posed = Posed::new(&hand, arm);
        let p = &posed.p;
        let (sq, th) = (geo.squeeze_mm, geo.finger_thickness_mm);
        if !(p.fingers.1.0 - t >= -sq && p.palm.1.0 - t >= -sq) {
            return None;
        }
        let half = hand.g / 2.0;
        let dh = (dg + g.mm_per_step.abs()) / 2.0 + m;
        let (h_lo, h_hi) = (half - dh, half + dh);
        // A band's ends at any pose of the stretch lie within these
        // (`None`: it may turn over, where a circle's span reads it otherwise).
        let swept = |(a1, a2): Interval| (a2 - a1 > 2.0 * t).then_some((a1 - t, a2 + t));
        let grown = |(lo, hi): Interval| (lo - t, hi + t);
        // Whatever the span within `outer`, the fingers take it without a
        // refusal and without shifting it: none, between them with room,
        // or wholly beyond one of them.
        let fits = |outer: Option<Interval>| match outer {
            None => true,
            Some((lo, hi)) => {
                (lo >= -h_lo + m && hi <= h_lo - m) || lo >= h_hi + th + m || hi <= -h_hi - th - m
            }
        };
        let palm = swept((p.palm.0.0 + sq, p.palm.0.1 - sq))?;
        let fingers_sq = swept((p.fingers.0.0 + sq, p.fingers.0.1 - sq))?;
        let fingers = swept(p.fingers.0)?;
        let pads = swept(p.pads.0)?;
        let low = posed.low;
        let mut out = Sensors::default();
        for s in &self.solids {
            // As the exact pass filters (a height not a number passes).
            let above = |top: f64| {
                matches!(
                    (low - t).partial_cmp(&top),
                    Some(std::cmp::Ordering::Greater)
                )
            };
            let hits = !above(s.top - sq);
            let sees = sense && !above(s.top);
            if !(hits || sees) {
                continue;
            }
            let d = ((posed.hx - s.bx).powi(2) + (posed.hy - s.by).powi(2)).sqrt();
            let r = posed.hr + s.br + 1.0;
            if d - 2.0 * t > r {
                continue;
            }
            // Asked at every pose of the stretch (else a sensor it
            // blocks at one may be left out at another).
            let always = d + 2.0 * t < r && low + t <= s.top;
            let rel = s.relative(hand.ct, hand.st);
            let local = s.local(rel.0, rel.1);
            let solid_z = (0.0, s.top);
            if hits {
                let palm_clear = overlap(grown(p.palm.1), solid_z) <= sq
                    || local
                        .span(palm.0, palm.1)
                        .is_none_or(|at| overlap(at, (-p.palm_half, p.palm_half)) <= sq - m);
                let fingers_clear = overlap(grown(p.fingers.1), solid_z) <= sq
                    || fits(local.span(fingers_sq.0, fingers_sq.1));
                if !(palm_clear && fingers_clear) {
                    return None;
                }
            }
            if !sees {
                continue;
            }
            // The probe's shift is nought all along.
            if !(overlap(grown(p.fingers.1), solid_z) <= 0.0
                || fits(local.span(fingers.0, fingers.1)))
            {
                return None;
            }
            for (upper, (a, z)) in [(true, p.upper), (false, p.lower)] {
                let clear = z + t < 0.0
                    || z - t > s.top
                    || local
                        .span(a - t, a + t)
                        .is_none_or(|(lo, hi)| hi < -h_hi - m || lo > h_hi + m);
                let blocked = || {
                    always
                        && z - t >= 0.0
                        && z + t <= s.top
                        && match (local.span(a - t, a - t), local.span(a + t, a + t)) {
                            (Some(e1), Some(e2)) => {
                                e1.0.max(e2.0) <= h_lo - m && e1.1.min(e2.1) >= -h_lo + m
                            }
                            _ => false,
                        }
                };
                if clear {
                    continue;
                }
                if !blocked() {
                    return None;
                }
                if upper {
                    out.upper_blocked = true;
                } else {
                    out.lower_blocked = true;
                }
            }
            // The switches stay open (a guarded move stops where one closes).
            let untouched = overlap(grown(p.pads.1), solid_z) <= 0.0
                || local.span(pads.0, pads.1).is_none_or(|(lo, hi)| {
                    (lo > -h_lo + TOUCH_MM + m && hi < h_lo - TOUCH_MM - m)
                        || lo >= h_hi + m
                        || hi <= -h_hi - m
                });
            if !untouched {
                return None;
            }
        }
        Some(out)
    }

    /// The solids of a world.
    pub fn new(solids: Vec<Solid>) -> Solids {
        Solids {
            solids,
            radius: Default::default(),
        }
    }

    /// `a.hypot(b).hypot(c)`, remembered for the last three lengths.
    fn hand_radius(&self, a: f64, b: f64, c: f64) -> f64 {
        let key = [a.to_bits(), b.to_bits(), c.to_bits()];
        let (k, r) = self.radius.get();
        // The empty slot's zeros are right too: 0.0.hypot(0.0) is 0.0.
        if k == key {
            return r;
        }
        let r = a.hypot(b).hypot(c);
        self.radius.set((key, r));
        r
    }

    /// The fingertip sensors at a pose.
    pub fn sense(&self, arm: &Arm, c: &Steps) -> Sensors {
        match HandAt::new(arm, c) {
            // Not asked of collisions, the scan answers the sensors.
            HandAt::Planar(h) => self
                .scan(&Posed::new(&h, arm), false, true)
                .unwrap_or_default(),
            HandAt::Spatial(h) => h.sense(self, arm),
        }
    }

    /// What the hand would run into at a pose, as a phrase.
    pub fn collision(&self, arm: &Arm, c: &Steps) -> Option<String> {
        self.meet(arm, c, false).err()
    }

    /// What the simulator asks at each motor step of a move: what the hand
    /// would run into at a pose ([`Solids::collision`]), else the sensors
    /// there when `sense` ([`Solids::sense`]; else the default). One hand
    /// and one look at each solid serve both questions.
    pub fn meet(&self, arm: &Arm, c: &Steps, sense: bool) -> Result<Sensors, String> {
        match HandAt::new(arm, c) {
            HandAt::Planar(h) => {
                let posed = Posed::new(&h, arm);
                if let Some(floor) = posed.floor() {
                    return Err(floor.into());
                }
                self.scan(&posed, true, sense)
                    .map_err(|(part, s, span)| Self::phrase(part, s, span, h.g))
            }
            HandAt::Spatial(h) => match h.collision(self, arm) {
                Some(m) => Err(m),
                None => Ok(if sense {
                    h.sense(self, arm)
                } else {
                    Sensors::default()
                }),
            },
        }
    }

    /// The fast path's one pass over the solids: the first one the hand
    /// runs into when `collide` (the part, the solid, the span refused),
    /// else the sensors when `sense`. Each solid the broad phase keeps is
    /// put in the hand's frame once ([`Solid::local`]) for all its spans;
    /// the answers are the plain path's ([`Solids::collision_plain`],
    /// [`Solids::sense_plain`]; `tests::the_fast_answers_are_the_plain_ones`).
    fn scan<'s>(
        &'s self,
        posed: &Posed,
        collide: bool,
        sense: bool,
    ) -> Result<Sensors, (Part, &'s Solid, Option<Interval>)> {
        let (hand, p, geo) = (&posed.hand, &posed.p, posed.geo);
        let (low, sq) = (posed.low, geo.squeeze_mm);
        let mut out = Sensors::default();
        for s in &self.solids {
            // The plain path's two filters, written as it writes them (a
            // height not a number passes one and not the other).
            let hits = collide
                && !matches!(
                    low.partial_cmp(&(s.top - sq)),
                    Some(std::cmp::Ordering::Greater)
                );
            let sees = sense && low <= s.top;
            if !(hits || sees) || posed.far(s) {
                continue;
            }
            let rel = s.relative(hand.ct, hand.st);
            let local = s.local(rel.0, rel.1);
            let span = |a1, a2| local.span(a1, a2);
            if hits && let Some((part, at)) = Self::collide(s, hand, p, geo, span) {
                return Err((part, s, at));
            }
            if sees {
                let pr = Self::probe(s, hand, p, geo, rel, span).sensors;
                out.upper_blocked |= pr.upper_blocked;
                out.lower_blocked |= pr.lower_blocked;
                out.touch_left |= pr.touch_left;
                out.touch_right |= pr.touch_right;
            }
        }
        Ok(out)
    }

    /// The plain path's [`Solids::sense`]: the hand built for this query
    /// alone, each span from the footprint (the reference the fast path is
    /// tested against).
    #[cfg(test)]
    pub(crate) fn sense_plain(&self, arm: &Arm, c: &Steps) -> Sensors {
        match HandAt::new(arm, c) {
            HandAt::Planar(h) => self.sense_planar(&h, arm),
            HandAt::Spatial(h) => h.sense(self, arm),
        }
    }

    /// [`Solids::sense_plain`] for a hand of the plane model.
    #[cfg(test)]
    pub(super) fn sense_planar(&self, hand: &Hand, arm: &Arm) -> Sensors {
        let hand = *hand;
        let geo = &arm.profile.geometry;
        let p = parts(&hand, geo, arm.gripper().open_mm);
        let mut out = Sensors::default();
        for (_, pr) in self.each_near(&hand, &p, geo) {
            let s = pr.sensors;
            out.upper_blocked |= s.upper_blocked;
            out.lower_blocked |= s.lower_blocked;
            out.touch_left |= s.touch_left;
            out.touch_right |= s.touch_right;
        }
        out
    }

    /// The object held between both closed switches, if any.
    pub fn held(&self, arm: &Arm, c: &Steps) -> Option<String> {
        match HandAt::new(arm, c) {
            HandAt::Planar(h) => self.held_planar(&h, arm),
            HandAt::Spatial(h) => h.held(self, arm),
        }
    }

    /// [`Solids::held`] for a hand of the plane model.
    pub(super) fn held_planar(&self, hand: &Hand, arm: &Arm) -> Option<String> {
        let hand = *hand;
        let geo = &arm.profile.geometry;
        let p = parts(&hand, geo, arm.gripper().open_mm);
        self.each_near(&hand, &p, geo)
            .find(|(_, pr)| pr.held)
            .map(|(s, _)| s.name.clone())
    }

    /// The plain path's [`Solids::collision`] (see [`Solids::sense_plain`]).
    #[cfg(test)]
    pub(crate) fn collision_plain(&self, arm: &Arm, c: &Steps) -> Option<String> {
        match HandAt::new(arm, c) {
            HandAt::Planar(h) => self.collision_planar(&h, arm),
            HandAt::Spatial(h) => h.collision(self, arm),
        }
    }

    /// What a part refused says ([`refusal`]); the palm's own phrase.
    fn phrase(part: Part, s: &Solid, span: Option<Interval>, g: f64) -> String {
        match part {
            Part::Palm => format!("the hand would run into `{}`", s.name),
            Part::Fingers(part) => refusal(part, &s.name, span, g),
        }
    }

    /// What the hand at a pose runs into first: the floor, if it does.
    fn floor(p: &Parts, sq: f64) -> Option<&'static str> {
        if p.fingers.1.0 < -sq {
            return Some("the fingers would run into the floor");
        }
        if p.palm.1.0 < -sq {
            return Some("the hand would run into the floor");
        }
        None
    }

    /// What the hand runs into of one solid (that the broad phase kept),
    /// the part and the span it refused, its spans from `span`.
    fn collide(
        s: &Solid,
        hand: &Hand,
        p: &Parts,
        geo: &Geometry,
        span: impl Fn(f64, f64) -> Option<Interval>,
    ) -> Option<(Part, Option<Interval>)> {
        let sq = geo.squeeze_mm;
        let solid_z = (0.0, s.top);
        if overlap(p.palm.1, solid_z) > sq
            && let Some(at) = span(p.palm.0.0 + sq, p.palm.0.1 - sq)
            && overlap(at, (-p.palm_half, p.palm_half)) > sq
        {
            return Some((Part::Palm, Some(at)));
        }
        if overlap(p.fingers.1, solid_z) > sq {
            let at = span(p.fingers.0.0 + sq, p.fingers.0.1 - sq);
            if let Err(part) = Self::fit(at, hand.g, geo, geo.max_slide_mm) {
                return Some((Part::Fingers(part), at));
            }
        }
        None
    }

    /// [`Solids::collision_plain`] for a hand of the plane model.
    #[cfg(test)]
    pub(super) fn collision_planar(&self, hand: &Hand, arm: &Arm) -> Option<String> {
        let hand = *hand;
        let geo = &arm.profile.geometry;
        let p = parts(&hand, geo, arm.gripper().open_mm);
        let sq = geo.squeeze_mm;
        if let Some(floor) = Self::floor(&p, sq) {
            return Some(floor.into());
        }
        let reach = geo.finger_reach_mm + hand.shift + geo.finger_length_mm / 2.0;
        let low = p.fingers.1.0.min(p.palm.1.0);
        for s in &self.solids {
            if low > s.top - sq || Self::far_from(s, &hand, reach, p.palm_half, p.height) {
                continue;
            }
            let (ce, se) = s.relative(hand.ct, hand.st);
            let span = |a1, a2| s.span(ce, se, a1, a2);
            if let Some((part, at)) = Self::collide(s, &hand, &p, geo, span) {
                return Some(Self::phrase(part, s, at, hand.g));
            }
        }
        None
    }

    /// Distance from the ultrasonic sensor to the nearest surface in its fan.
    pub fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64> {
        let geo = &arm.profile.geometry;
        let waist = arm.pose(c).bearing;
        let (st, ct) = waist.to_radians().sin_cos();
        let cone = Cone::new(geo.sonar_half_angle_deg);
        self.solids
            .iter()
            .filter(|s| geo.sonar_height_mm <= s.top)
            .filter_map(|s| s.echo(ct, st, geo.sonar_forward_mm, &cone))
            .min_by(f64::total_cmp)
    }
}

/// How much farther than `travel` from `from` to `from + steps` any point
/// of the hand (`hand_r` from its origin) may go on the way, mm. The motor
/// steps lie within a count of each motor of the straight line in counts
/// (each is rounded, as are a stretch's ends), along which the angles are
/// affine and `travel` bounds the motion; a pitch or forearm angle made of
/// two motors may leave the ends' range there by a count. So: a count of
/// each moving motor more, one at a time, and of the gripper.
fn count_wiggle(arm: &Arm, from: &Steps, steps: &Steps, hand_r: f64) -> f64 {
    let g = arm.gripper();
    let open = g.open_mm;
    let mut wiggle =
        g.mm_per_step.abs() * (0.5 + arm.profile.geometry.finger_forward_mm / open.max(1e-9));
    for (k, &d) in steps.iter().enumerate() {
        if d != 0 && k != g.motor {
            let mut one = *from;
            one[k] += d.signum();
            wiggle += arm.kinematics().travel(from, &one, hand_r);
        }
    }
    wiggle
}

/// The lateral extent of a circle centred at `ca` along the hand and `cv`
/// across it, where its part in the band `[a1, a2]` along the hand lies;
/// `None` if the band misses it ([`Solid::span`] and [`Local::span`]).
#[inline]
fn circle_span(ca: f64, cv: f64, radius: f64, a1: f64, a2: f64) -> Option<Interval> {
    let h = if ca < a1 {
        a1 - ca
    } else if ca > a2 {
        ca - a2
    } else {
        0.0
    };
    if h >= radius {
        return None;
    }
    let half = (radius * radius - h * h).sqrt();
    Some((cv - half, cv + half))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Profile;

    fn boxed(bearing: f64) -> Solid {
        Solid::new(
            "b",
            Footprint::Rect {
                near: 320.0,
                far: 380.0,
                half_width: 30.0,
            },
            bearing,
            0.0,
            150.0,
        )
    }

    #[test]
    fn echo_of_a_facing_box_is_its_near_face() {
        let cone = Cone::new(2.5);
        let b = boxed(10.0);
        let (s, c) = 10f64.to_radians().sin_cos();
        let d = b.echo(c, s, 120.0, &cone).unwrap();
        assert!((d - 200.0).abs() < 1e-9, "{d}");
        // Just off the bearing the face is still straight ahead.
        let (s, c) = 11f64.to_radians().sin_cos();
        let d = b.echo(c, s, 120.0, &cone).unwrap();
        assert!(
            (d - (320.0 - 120.0 * 1f64.to_radians().cos())).abs() < 1e-9,
            "{d}"
        );
        // Far off, nothing.
        let (s, c) = 40f64.to_radians().sin_cos();
        assert_eq!(b.echo(c, s, 120.0, &cone), None);
    }

    #[test]
    fn echo_of_a_cylinder_is_its_nearest_point() {
        let cone = Cone::new(2.5);
        let s = Solid::new(
            "c",
            Footprint::Circle {
                centre: 346.5,
                radius: 26.5,
            },
            -5.0,
            0.0,
            133.0,
        );
        let (sn, cs) = (-5f64).to_radians().sin_cos();
        assert!((s.echo(cs, sn, 120.0, &cone).unwrap() - 200.0).abs() < 1e-9);
        // Off-centre the echo is longer, and it ends past the tangent.
        let (sn, cs) = (-9f64).to_radians().sin_cos();
        let d = s.echo(cs, sn, 120.0, &cone).unwrap();
        assert!(d > 200.5 && d < 230.0, "{d}");
    }

    #[test]
    fn spans_of_a_rotated_box_and_a_circle() {
        let b = boxed(0.0);
        assert_eq!(b.span(1.0, 0.0, 300.0, 330.0), Some((-30.0, 30.0)));
        assert_eq!(b.span(1.0, 0.0, 200.0, 300.0), None);
        let c = Solid::new(
            "c",
            Footprint::Circle {
                centre: 350.0,
                radius: 30.0,
            },
            0.0,
            0.0,
            100.0,
        );
        let (lo, hi) = c.span(1.0, 0.0, 330.0, 335.0).unwrap();
        assert!((hi + lo).abs() < 1e-12 && (hi - (900.0f64 - 225.0).sqrt()).abs() < 1e-9);
    }

    #[test]
    fn the_beam_blocks_in_front_of_a_box_and_clears_above_it() {
        let arm = Arm::new(Profile::rm101());
        let scene = Solids::new(vec![boxed(0.0)]);
        // Wrist at X=230, Z=-60: the beams 330 mm out, 143 and 137 mm up.
        let d = arm
            .cartesian_move(&Steps::ZERO, 230.0, -60.0, None)
            .unwrap();
        let c = Arm::apply(&Steps::ZERO, &d);
        let s = scene.sense(&arm, &c);
        assert!(s.upper_blocked && s.lower_blocked && !s.touch_left, "{s:?}");
        assert_eq!(scene.collision(&arm, &c), None);
        // Between the beams: the box's top is 150 mm.
        let d = arm
            .cartesian_move(&Steps::ZERO, 230.0, -50.0, None)
            .unwrap();
        let c = Arm::apply(&Steps::ZERO, &d);
        let s = scene.sense(&arm, &c);
        assert!(!s.upper_blocked && s.lower_blocked, "{s:?}");
        let d = arm.cartesian_move(&Steps::ZERO, 230.0, 0.0, None).unwrap();
        let c = Arm::apply(&Steps::ZERO, &d);
        assert!(!scene.sense(&arm, &c).upper_blocked);
        assert_eq!(scene.collision(&arm, &c), None);
    }

    /// A solid of a random world about the hand's reach: any shape, any
    /// bearing ahead, any size; worlds may overlap (the queries do not care).
    fn random_solid(k: u8, v: [f64; 6]) -> Solid {
        let [bearing, near, a, b, turn, top] = v;
        let fp = match k % 3 {
            0 => Footprint::Rect {
                near,
                far: near + a,
                half_width: b / 2.0,
            },
            1 => {
                let (sin, cos) = turn.to_radians().sin_cos();
                Footprint::Turned {
                    centre: near + a / 2.0,
                    half_depth: a / 2.0,
                    half_width: b / 2.0,
                    cos,
                    sin,
                }
            }
            _ => Footprint::Circle {
                centre: near + a / 2.0,
                radius: a / 2.0,
            },
        };
        Solid::new("o", fp, bearing, top * 0.3 * (k / 3) as f64, top)
    }

    /// Counters near the hand pose (x, z, bearing, pitch) with the gripper
    /// at `grip` mm, every motor then moved by `jitter` (a roll motor's
    /// steps give a hand in space); `None` out of reach.
    fn random_pose(arm: &Arm, v: [f64; 5], jitter: [i64; 6]) -> Option<Steps> {
        use crate::kinematics::ToolTarget;
        let [x, z, bearing, pitch, grip] = v;
        let t = ToolTarget {
            x,
            z,
            bearing: Some(bearing),
            pitch: Some(pitch),
            roll: None,
        };
        let c = Arm::apply(&Steps::ZERO, &arm.tool_move(&Steps::ZERO, &t).ok()?);
        let c = Arm::apply(&c, &arm.grip_move(&c, grip).ok()?);
        let mut j = Steps::ZERO;
        for (m, d) in jitter.into_iter().enumerate() {
            j[m] = d;
        }
        Some(Arm::apply(&c, &j))
    }

    /// Every question the fast path answers, against the plain path at the
    /// same pose: what each says, and which outcome it was (for coverage).
    fn agree(scene: &Solids, arm: &Arm, c: &Steps) -> [bool; 4] {
        let plain = (scene.collision_plain(arm, c), scene.sense_plain(arm, c));
        assert_eq!(scene.collision(arm, c), plain.0, "collision at {c:?}");
        assert_eq!(scene.sense(arm, c), plain.1, "sense at {c:?}");
        let want = match &plain.0 {
            Some(m) => Err(m.clone()),
            None => Ok(plain.1),
        };
        assert_eq!(scene.meet(arm, c, true), want, "meet at {c:?}");
        let bare = want.clone().map(|_| Sensors::default());
        assert_eq!(scene.meet(arm, c, false), bare, "meet, unsensed, at {c:?}");
        let s = plain.1;
        [
            plain.0.is_some(),
            s.upper_blocked || s.lower_blocked,
            s.touch_left || s.touch_right,
            s.upper_blocked != s.lower_blocked,
        ]
    }

    #[test]
    fn the_fast_answers_are_the_plain_ones() {
        // Random worlds of one to four solids and random hands about them;
        // each kind of answer must be met often enough to have been compared.
        let arm = Arm::new(Profile::rm101());
        let mut seed = 0x5eed_u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut seen = [0usize; 4];
        let mut asked = 0;
        for _ in 0..300 {
            let n = 1 + (rnd() * 4.0) as usize;
            let scene = Solids::new(
                (0..n)
                    .map(|_| {
                        let k = (rnd() * 6.0) as u8;
                        let mut v = [0.0; 6];
                        for (x, (lo, hi)) in v.iter_mut().zip([
                            (-30.0, 30.0),
                            (200.0, 380.0),
                            (5.0, 90.0),
                            (5.0, 90.0),
                            (-90.0, 90.0),
                            (30.0, 220.0),
                        ]) {
                            *x = lo + rnd() * (hi - lo);
                        }
                        random_solid(k, v)
                    })
                    .collect(),
            );
            for _ in 0..60 {
                let v = [
                    130.0 + rnd() * 270.0,
                    -170.0 + rnd() * 200.0,
                    -35.0 + rnd() * 70.0,
                    if rnd() < 0.5 {
                        0.0
                    } else {
                        -90.0 + rnd() * 120.0
                    },
                    rnd() * 70.0,
                ];
                let mut jitter = [0i64; 6];
                if rnd() < 0.3 {
                    for j in &mut jitter {
                        *j = (rnd() * 41.0) as i64 - 20;
                    }
                }
                let Some(c) = random_pose(&arm, v, jitter) else {
                    continue;
                };
                asked += 1;
                for (n, on) in seen.iter_mut().zip(agree(&scene, &arm, &c)) {
                    *n += on as usize;
                }
            }
        }
        assert!(asked > 5000, "{asked}");
        // Measured: [3855, 739, 361, 97] of 13 336 (a top between the beams is rare).
        assert!(seen.iter().all(|&n| n >= 50), "{seen:?} of {asked}");
    }

    /// A guarded move near a world: from counters `c` to the hand moved
    /// by (dx, dz) mm and its pitch by `dp`°, at the same bearing and
    /// unrolled, the gripper moved to `grip` mm when given; `None` out of reach.
    fn nearby_move(
        arm: &Arm,
        c: &Steps,
        [dx, dz, dp]: [f64; 3],
        grip: Option<f64>,
    ) -> Option<Steps> {
        use crate::kinematics::ToolTarget;
        let p = arm.pose(c);
        let t = ToolTarget {
            x: p.x + dx,
            z: p.z + dz,
            bearing: Some(p.bearing),
            pitch: Some(p.pitch + dp),
            roll: None,
        };
        let mut steps = arm.tool_move(c, &t).ok()?;
        if let Some(mm) = grip {
            let g = arm.gripper().motor;
            steps[g] = arm.grip_move(c, mm).ok()?[g];
        }
        Some(steps)
    }

    /// One move cut into stretches of `cut` motor steps (its last may be
    /// shorter): every stretch [`Solids::steady`] answers is checked at
    /// each of its motor steps against [`Solids::meet`], and the first
    /// motor step at which the answer differs from the first's is the same
    /// asked stretch by stretch as step by step. Counts (answered, answered
    /// with a beam blocked, answered where `untouched` is not).
    fn steady_agrees(
        scene: &Solids,
        arm: &Arm,
        start: &Steps,
        steps: &Steps,
        sense: bool,
        cut: u64,
    ) -> [usize; 3] {
        use crate::machine::interpolate;
        let n = crate::machine::ticks(steps);
        let at = |tick: u64| start.apply(&interpolate(steps, tick, n));
        let every: Vec<_> = (0..=n).map(|k| scene.meet(arm, &at(k), sense)).collect();
        let (ends, level) = (arm.pose(&at(n)), arm.pose(start));
        if !(level.roll == 0.0 && ends.roll == 0.0 && level.bearing == ends.bearing) {
            return [0; 3];
        }
        let changes = every.iter().position(|a| *a != every[0]);
        let (mut counts, mut t, mut chunked) = ([0; 3], 0, None);
        while t < n {
            let end = (t + cut).min(n);
            let (from, to) = (at(t), at(end));
            if let Some(s) = scene.steady(arm, &from, &from.to(&to), sense) {
                for k in t..=end {
                    assert_eq!(
                        every[k as usize],
                        Ok(s),
                        "steady from {from:?} to {to:?}, step {k} of {n} ({steps:?} from {start:?})"
                    );
                }
                counts[0] += 1;
                counts[1] += (s.upper_blocked || s.lower_blocked) as usize;
                counts[2] += !scene.untouched(arm, &from, &from.to(&to)) as usize;
            } else if chunked.is_none() {
                chunked = (t..=end).find(|&k| every[k as usize] != every[0]);
            }
            t = end;
        }
        assert_eq!(
            chunked.map(|k| k as usize),
            changes,
            "first change, {steps:?} from {start:?}"
        );
        counts
    }

    #[test]
    fn steady_answers_are_every_steps() {
        // Random worlds of one to four solids, guarded moves about the
        // first (its near face, its top, the fingers either side of it),
        // cut into stretches of 2 to 24 motor steps.
        let arm = Arm::new(Profile::rm101());
        let shoulder = arm.profile.geometry.shoulder_height_mm;
        let mut seed = 0x57ead_u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut moves, mut counts) = (0, [0usize; 3]);
        for _ in 0..250 {
            let n = 1 + (rnd() * 4.0) as usize;
            let solids: Vec<Solid> = (0..n)
                .map(|_| {
                    let k = (rnd() * 6.0) as u8;
                    let mut v = [0.0; 6];
                    for (x, (lo, hi)) in v.iter_mut().zip([
                        (-30.0, 30.0),
                        (200.0, 380.0),
                        (5.0, 60.0),
                        (5.0, 60.0),
                        (-90.0, 90.0),
                        (30.0, 220.0),
                    ]) {
                        *x = lo + rnd() * (hi - lo);
                    }
                    random_solid(k, v)
                })
                .collect();
            let first = solids[0].clone();
            let bearing = first.sin.atan2(first.cos).to_degrees();
            let near = first.nearest_to_waist();
            let scene = Solids::new(solids);
            for _ in 0..12 {
                let v = [
                    near - 60.0 + rnd() * 80.0,
                    first.top - shoulder - 40.0 + rnd() * 60.0,
                    bearing - 4.0 + rnd() * 8.0,
                    if rnd() < 0.6 {
                        0.0
                    } else {
                        -60.0 + rnd() * 70.0
                    },
                    rnd() * 70.0,
                ];
                let Some(c) = random_pose(&arm, v, [0; 6]) else {
                    continue;
                };
                let d = [
                    (rnd() - 0.5) * 30.0,
                    (rnd() - 0.5) * 30.0,
                    if rnd() < 0.7 {
                        0.0
                    } else {
                        (rnd() - 0.5) * 10.0
                    },
                ];
                let grip = (rnd() < 0.4).then(|| rnd() * 70.0);
                let Some(steps) = nearby_move(&arm, &c, d, grip) else {
                    continue;
                };
                let cut = 2 + (rnd() * 23.0) as u64;
                moves += 1;
                for sense in [true, false] {
                    let got = steady_agrees(&scene, &arm, &c, &steps, sense, cut);
                    for (n, k) in counts.iter_mut().zip(got) {
                        *n += k;
                    }
                }
            }
        }
        assert!(moves > 1000, "{moves}");
        eprintln!("{moves} moves: {counts:?}");
        assert!(
            counts.iter().all(|&n| n >= 100),
            "{counts:?} of {moves} moves"
        );
    }

    proptest::proptest! {
        /// The same over proptest's worlds and poses (it shrinks a
        /// failure): hands about the first solid (its bearing, its near
        /// side, its top), half of them moved off the plane model.
        #[test]
        fn the_fast_answers_are_the_plain_ones_anywhere(
            world in proptest::collection::vec(
                (0u8..6, [-40.0..40.0f64, 150.0..420.0, 1.0..150.0, 1.0..150.0, -90.0..90.0, 1.0..300.0]),
                1..6,
            ),
            poses in proptest::collection::vec(
                ([-10.0..10.0f64, -160.0..40.0, -80.0..40.0, -100.0..40.0, 0.0..80.0],
                 proptest::prop_oneof![
                     proptest::strategy::Just([0i64; 6]),
                     [-25i64..25, -25..25, -25..25, -25..25, -25..25, -25..25],
                 ]),
                1..40,
            ),
        ) {
            let arm = Arm::new(Profile::rm101());
            let [bearing, near, .., top] = world[0].1;
            let shoulder = arm.profile.geometry.shoulder_height_mm;
            let scene = Solids::new(world.into_iter().map(|(k, v)| random_solid(k, v)).collect());
            for ([db, dx, dz, pitch, grip], jitter) in poses {
                let v = [near + dx, top - shoulder + dz, bearing + db, pitch, grip];
                if let Some(c) = random_pose(&arm, v, jitter) {
                    agree(&scene, &arm, &c);
                }
            }
        }
    }
}
