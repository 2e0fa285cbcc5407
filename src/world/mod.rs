//! World files (TOML): the air temperature and the objects on the floor
//! around the arm. Parsing and validation live here; errors name the key and
//! its line. The simulator senses the world through
//! [`crate::machine::sim::Environment`], answered by [`geometry`].

pub mod geometry;
pub mod hand3d;

use crate::kinematics::{Arm, Steps};
use geometry::{Footprint, Solid, Solids};
use serde::Deserialize;
use std::cell::OnceCell;

/// Object shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    Box,
    Cylinder,
}

/// One object, as written in the file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Object {
    pub name: String,
    pub shape: Shape,
    /// Bearing of the centre from the waist axis; positive to the right.
    pub direction_deg: f64,
    /// Waist axis to the nearest point of the face toward the robot, mm.
    pub distance_mm: f64,
    /// Box: across the bearing.
    pub width_mm: Option<f64>,
    /// Box: along the bearing.
    pub depth_mm: Option<f64>,
    /// Cylinder.
    pub diameter_mm: Option<f64>,
    /// The object itself.
    pub height_mm: f64,
    /// The pedestal it stands on (same footprint); 0 = the floor.
    #[serde(default)]
    pub platform_mm: f64,
    /// Box: turned about its upright centre line from facing the waist
    /// axis, degrees, positive clockwise seen from above; its centre stays
    /// where the unturned box's is. 0 = facing the waist axis.
    #[serde(default)]
    pub turn_deg: f64,
}

impl Object {
    /// Height of the object's top above the floor.
    pub fn top_mm(&self) -> f64 {
        self.platform_mm + self.height_mm
    }
}

impl Object {
    /// The object as a solid for the simulator's queries (pedestal included).
    pub fn solid(&self) -> Solid {
        let footprint = match self.shape {
            Shape::Box if self.turn_deg != 0.0 => {
                let depth = self.depth_mm.unwrap_or(0.0);
                let (sin, cos) = self.turn_deg.to_radians().sin_cos();
                Footprint::Turned {
                    centre: self.distance_mm + depth / 2.0,
                    half_depth: depth / 2.0,
                    half_width: self.width_mm.unwrap_or(0.0) / 2.0,
                    cos,
                    sin,
                }
            }
            Shape::Box => Footprint::Rect {
                near: self.distance_mm,
                far: self.distance_mm + self.depth_mm.unwrap_or(0.0),
                half_width: self.width_mm.unwrap_or(0.0) / 2.0,
            },
            Shape::Cylinder => {
                let r = self.diameter_mm.unwrap_or(0.0) / 2.0;
                Footprint::Circle {
                    centre: self.distance_mm + r,
                    radius: r,
                }
            }
        };
        Solid::new(
            &self.name,
            footprint,
            self.direction_deg,
            self.platform_mm,
            self.top_mm(),
        )
    }

    /// Width across the bearing, mm.
    pub fn width(&self) -> f64 {
        self.width_mm.or(self.diameter_mm).unwrap_or(0.0)
    }
}

/// A world.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// Air temperature, °C; default [`DEFAULT_TEMPERATURE_C`].
    #[serde(default = "default_temperature")]
    pub temperature_c: f64,
    #[serde(default, rename = "object")]
    pub objects: Vec<Object>,
    /// The objects as solids, built on first use.
    #[serde(skip)]
    solids: OnceCell<Solids>,
}

impl Default for World {
    fn default() -> Self {
        World::new(DEFAULT_TEMPERATURE_C, vec![])
    }
}

/// The air temperature of a world that gives none, °C: the paper's
/// calibration temperature (docs/method.md), as the built-in profile's.
pub const DEFAULT_TEMPERATURE_C: f64 = 31.0;

fn default_temperature() -> f64 {
    DEFAULT_TEMPERATURE_C
}

/// A world file that could not be used.
pub type WorldError = crate::diag::FileError;

impl World {
    pub fn new(temperature_c: f64, objects: Vec<Object>) -> World {
        World {
            temperature_c,
            objects,
            solids: OnceCell::new(),
        }
    }

    /// The solids the simulator queries.
    pub fn solids(&self) -> &Solids {
        self.solids
            .get_or_init(|| Solids::new(self.objects.iter().map(Object::solid).collect()))
    }

    /// Check a world built in code (generated worlds) as a file would be.
    pub fn validated(self) -> Result<World, WorldError> {
        self.validate("")?;
        Ok(self)
    }

    /// Parse and validate a world file.
    pub fn from_toml(text: &str) -> Result<World, WorldError> {
        let w: World = toml::from_str(text).map_err(|e| WorldError {
            message: e.message().trim().to_string(),
            span: e.span(),
        })?;
        w.validate(text)?;
        Ok(w)
    }

    /// Refuse an object the hand meets at the home pose (it runs into it,
    /// or a touch switch closes on it): every move would start in a
    /// collision. Needs the profile, so it is checked where world and
    /// profile meet; `text` is the world file, for the object's line.
    pub fn check_home(&self, arm: &Arm, text: &str) -> Result<(), WorldError> {
        let home = Steps::ZERO;
        for (i, s) in self.solids().solids.iter().enumerate() {
            let one = Solids::new(vec![s.clone()]);
            let sensors = one.sense(arm, &home);
            let meets = one.collision(arm, &home).or_else(|| {
                (sensors.touch_left || sensors.touch_right)
                    .then(|| format!("a touch switch would close on `{}`", s.name))
            });
            if let Some(what) = meets {
                return Err(WorldError {
                    message: format!(
                        "object `{}` is where the hand is at the home pose ({what}): nothing could move",
                        s.name
                    ),
                    span: table_span(text, i),
                });
            }
        }
        Ok(())
    }

    /// The overlapping pair (earlier, later) whose later object comes first
    /// in the file, if any (public for benches/world.rs).
    #[doc(hidden)]
    pub fn first_overlap(&self) -> Option<(usize, usize)> {
        let solids = &self.solids().solids;
        let boxes: Vec<[f64; 4]> = solids.iter().map(floor_box).collect();
        let mut worst: Option<(usize, usize)> = None;
        meeting_pairs(&boxes, |i, j| {
            let (early, late) = if i < j { (i, j) } else { (j, i) };
            if worst.is_some_and(|(e, l)| (l, e) <= (late, early)) {
                return;
            }
            let (p, o) = (&solids[early], &solids[late]);
            // Both ways: either may enclose the other.
            if overlaps(p, o) || overlaps(o, p) {
                worst = Some((early, late));
            }
        });
        worst
    }

    fn validate(&self, text: &str) -> Result<(), WorldError> {
        let table_span = |i: usize| table_span(text, i);
        // The value's own span (toml's), or the object's table when the key is absent.
        let key_span =
            |i: usize, key: &str| crate::diag::toml_span(text, &format!("object.{i}.{key}"));
        if !(-40.0..=60.0).contains(&self.temperature_c) {
            return Err(WorldError {
                message: format!(
                    "`temperature_c` = {} is outside -40…60 °C",
                    self.temperature_c
                ),
                span: crate::diag::toml_span(text, "temperature_c"),
            });
        }
        if self.objects.len() > MAX_OBJECTS {
            return Err(WorldError {
                message: format!(
                    "the world has {} objects; the limit is {MAX_OBJECTS}",
                    self.objects.len()
                ),
                span: table_span(MAX_OBJECTS),
            });
        }
        let mut names = std::collections::HashSet::new();
        for (i, o) in self.objects.iter().enumerate() {
            let bad = |key: &str, why: String| WorldError {
                message: format!("object `{}`: `{key}` {why}", o.name),
                span: key_span(i, key),
            };
            let positive = |key: &str, v: Option<f64>| -> Result<f64, WorldError> {
                match v {
                    None => Err(bad(
                        key,
                        format!("is required for a {:?}", o.shape).to_lowercase(),
                    )),
                    Some(v) if !(v.is_finite() && v > 0.0) => {
                        Err(bad(key, format!("must be a positive number, got {v}")))
                    }
                    Some(v) => Ok(v),
                }
            };
            match o.shape {
                Shape::Box => {
                    positive("width_mm", o.width_mm)?;
                    positive("depth_mm", o.depth_mm)?;
                    if o.diameter_mm.is_some() {
                        return Err(bad(
                            "diameter_mm",
                            "is for cylinders; a box has width_mm and depth_mm".into(),
                        ));
                    }
                }
                Shape::Cylinder => {
                    positive("diameter_mm", o.diameter_mm)?;
                    if o.width_mm.is_some() || o.depth_mm.is_some() {
                        return Err(bad(
                            "width_mm",
                            "is for boxes; a cylinder has diameter_mm".into(),
                        ));
                    }
                    if o.turn_deg != 0.0 {
                        return Err(bad(
                            "turn_deg",
                            "is for boxes: a cylinder looks the same turned".into(),
                        ));
                    }
                }
            }
            if !(o.turn_deg.is_finite() && (-90.0..=90.0).contains(&o.turn_deg)) {
                return Err(bad(
                    "turn_deg",
                    format!(
                        "must be within -90…90 (a box turned further is the same box), got {}",
                        o.turn_deg
                    ),
                ));
            }
            positive("height_mm", Some(o.height_mm))?;
            positive("distance_mm", Some(o.distance_mm))?;
            if !(o.platform_mm.is_finite() && o.platform_mm >= 0.0) {
                return Err(bad(
                    "platform_mm",
                    format!("must be 0 or more, got {}", o.platform_mm),
                ));
            }
            if !(o.direction_deg.is_finite() && (-180.0..=180.0).contains(&o.direction_deg)) {
                return Err(bad(
                    "direction_deg",
                    format!("must be within -180…180, got {}", o.direction_deg),
                ));
            }
            if !names.insert(o.name.as_str()) {
                return Err(bad("name", "is used twice".into()));
            }
            let nearest = o.solid().nearest_to_waist();
            if o.distance_mm < MIN_DISTANCE_MM || nearest < MIN_DISTANCE_MM {
                let d = if o.distance_mm < MIN_DISTANCE_MM {
                    format!("= {}", o.distance_mm)
                } else {
                    format!(
                        "= {} puts a corner {nearest:.1} mm from the waist axis: it",
                        o.distance_mm
                    )
                };
                return Err(bad(
                    "distance_mm",
                    format!(
                        "{d} is inside the robot's base (objects start {MIN_DISTANCE_MM} mm from the waist axis)"
                    ),
                ));
            }
        }
        // Overlaps: only objects whose bounding boxes meet are compared
        // (a grid finds them), so a world of many small objects is checked
        // in about linear time. The error names the pair whose later object
        // comes first in the file (then the earlier one), in any order of
        // search.
        if let Some((early, late)) = self.first_overlap() {
            let (p, o) = (&self.objects[early], &self.objects[late]);
            return Err(WorldError {
                message: format!(
                    "object `{}`: `distance_mm` puts it inside `{}`: objects may not overlap",
                    o.name, p.name
                ),
                span: key_span(late, "distance_mm"),
            });
        }
        Ok(())
    }
}

/// Object `i`'s table in a world file, to point at (toml's span of it:
/// a `[[object]]` table or an inline one).
fn table_span(text: &str, i: usize) -> Option<std::ops::Range<usize>> {
    crate::diag::toml_span(text, &format!("object.{i}"))
}

/// Most objects in one world (validation, and every sensor query, grow with it).
pub const MAX_OBJECTS: usize = 10_000;

/// A solid's footprint's bounding box in the floor plane: [x0, x1, y0, y1].
fn floor_box(s: &Solid) -> [f64; 4] {
    let pts: Vec<(f64, f64)> = match s.footprint {
        Footprint::Rect { .. } | Footprint::Turned { .. } => {
            s.corners().into_iter().flatten().collect()
        }
        Footprint::Circle { centre, radius } => {
            let (x, y) = (centre * s.cos, centre * s.sin);
            vec![(x - radius, y - radius), (x + radius, y + radius)]
        }
    };
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    for (x, y) in pts {
        b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
    }
    b
}

/// Objects may not stand nearer the waist axis than this (the robot's base), mm.
pub const MIN_DISTANCE_MM: f64 = 150.0;

/// Every pair of boxes ([x0, x1, y0, y1]) that meet, each once, by a
/// hierarchical uniform grid: the cell of level 0 is the boxes' median
/// extent, each level doubles it, and a box is bucketed at the level whose
/// cell is at least its extent (so in at most 2 × 2 cells). A box looks for
/// partners at its own level and every coarser one (again at most 2 × 2
/// cells each), and a pair is visited only in the cell holding the lower
/// corner of the two boxes' intersection, so once.
fn meeting_pairs(boxes: &[[f64; 4]], mut visit: impl FnMut(usize, usize)) {
    use std::collections::HashMap;
    if boxes.len() < 2 {
        return;
    }
    let extent = |b: &[f64; 4]| (b[1] - b[0]).max(b[3] - b[2]);
    let mut extents: Vec<f64> = boxes.iter().map(extent).collect();
    let mid = extents.len() / 2;
    // Twice the median extent: most boxes then lie in one or two cells.
    let base = 2.0
        * extents
            .select_nth_unstable_by(mid, f64::total_cmp)
            .1
            .max(1e-6);
    let level = |b: &[f64; 4]| (extent(b) / base).log2().ceil().max(0.0) as i32;
    let size = |l: i32| base * 2f64.powi(l);
    // Saturating casts: a far-off box lands in an edge cell, still correct.
    let cell = |v: f64, l: i32| (v / size(l)).floor() as i64;
    let mut grid: HashMap<(i32, i64, i64), Vec<usize>> = HashMap::new();
    let mut levels: Vec<i32> = Vec::new();
    let levels_of: Vec<i32> = boxes.iter().map(level).collect();
    for (i, b) in boxes.iter().enumerate() {
        let l = levels_of[i];
        if let Err(k) = levels.binary_search(&l) {
            levels.insert(k, l);
        }
        for cx in cell(b[0], l)..=cell(b[1], l) {
            for cy in cell(b[2], l)..=cell(b[3], l) {
                grid.entry((l, cx, cy)).or_default().push(i);
            }
        }
    }
    for (i, b) in boxes.iter().enumerate() {
        let own = levels_of[i];
        for &l in levels.iter().filter(|&&l| l >= own) {
            for cx in cell(b[0], l)..=cell(b[1], l) {
                for cy in cell(b[2], l)..=cell(b[3], l) {
                    let Some(there) = grid.get(&(l, cx, cy)) else {
                        continue;
                    };
                    for &j in there {
                        // A pair at one level is taken from its first box.
                        if l == own && j <= i {
                            continue;
                        }
                        let c = &boxes[j];
                        if c[0] > b[1] || b[0] > c[1] || c[2] > b[3] || b[2] > c[3] {
                            continue;
                        }
                        if cell(b[0].max(c[0]), l) == cx && cell(b[2].max(c[2]), l) == cy {
                            visit(i, j);
                        }
                    }
                }
            }
        }
    }
}

/// Whether two objects' footprints overlap (sampled on the second's outline).
fn overlaps(sa: &Solid, sb: &Solid) -> bool {
    // Points of b's footprint boundary, in the floor plane.
    let outline: Vec<(f64, f64)> = match sb.footprint {
        Footprint::Rect {
            near,
            far,
            half_width,
        } => {
            let mut v = vec![];
            for i in 0..=8 {
                let t = i as f64 / 8.0;
                let u = near + t * (far - near);
                let w = -half_width + t * 2.0 * half_width;
                v.extend([(u, -half_width), (u, half_width), (near, w), (far, w)]);
            }
            v
        }
        Footprint::Circle { centre, radius } => (0..32)
            .map(|i| {
                let t = i as f64 * std::f64::consts::TAU / 32.0;
                (centre + radius * t.cos(), radius * t.sin())
            })
            .chain(std::iter::once((centre, 0.0)))
            .collect(),
        Footprint::Turned {
            centre,
            half_depth,
            half_width,
            cos,
            sin,
        } => {
            // The unturned box's outline, turned about its centre.
            let mut v = vec![];
            for i in 0..=8 {
                let t = i as f64 / 8.0;
                let p = -half_depth + t * 2.0 * half_depth;
                let q = -half_width + t * 2.0 * half_width;
                v.extend([
                    (p, -half_width),
                    (p, half_width),
                    (-half_depth, q),
                    (half_depth, q),
                ]);
            }
            v.into_iter()
                .map(|(p, q)| (centre + p * cos - q * sin, p * sin + q * cos))
                .collect()
        }
    };
    outline.into_iter().any(|(u, w)| {
        let (x, y) = (u * sb.cos - w * sb.sin, u * sb.sin + w * sb.cos);
        // Into a's frame.
        let (ua, wa) = (x * sa.cos + y * sa.sin, -x * sa.sin + y * sa.cos);
        match sa.footprint {
            Footprint::Rect {
                near,
                far,
                half_width,
            } => ua > near && ua < far && wa.abs() < half_width,
            Footprint::Circle { centre, radius } => (ua - centre).hypot(wa) < radius,
            Footprint::Turned {
                centre,
                half_depth,
                half_width,
                cos,
                sin,
            } => {
                let (p, q) = (
                    (ua - centre) * cos + wa * sin,
                    -(ua - centre) * sin + wa * cos,
                );
                p.abs() < half_depth && q.abs() < half_width
            }
        }
    })
}

/// Every world has a floor, an empty one too: the hand can run into it
/// ([`Solids::collision`]), so no world is empty to the simulator.
impl crate::machine::sim::Environment for World {
    fn is_empty(&self) -> bool {
        false
    }
    fn untouched(&self, arm: &Arm, start: &Steps, steps: &Steps) -> bool {
        self.solids().untouched(arm, start, steps)
    }
    fn answers_key(&self) -> Option<String> {
        // Debug prints every float exactly (the shortest text that reads back).
        Some(format!("{:?}", self.solids().solids))
    }
    fn sense(&self, arm: &Arm, c: &Steps) -> crate::machine::Sensors {
        self.solids().sense(arm, c)
    }
    fn collision(&self, arm: &Arm, c: &Steps) -> Option<String> {
        self.solids().collision(arm, c)
    }
    fn meet(&self, arm: &Arm, c: &Steps, sense: bool) -> Result<crate::machine::Sensors, String> {
        self.solids().meet(arm, c, sense)
    }
    fn steady(
        &self,
        arm: &Arm,
        from: &Steps,
        steps: &Steps,
        sense: bool,
    ) -> Option<crate::machine::Sensors> {
        self.solids().steady(arm, from, steps, sense)
    }
    fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64> {
        self.solids().echo_mm(arm, c)
    }
    fn temperature_c(&self) -> f64 {
        self.temperature_c
    }
    fn held(&self, arm: &Arm, c: &Steps) -> Option<String> {
        self.solids().held(arm, c)
    }
}

/// The paper's case a (docs/method.md §6.4), the world `arm run` uses when none is given.
pub const PAPER_A_TOML: &str = include_str!("../../scripts/worlds/paper-a.toml");

/// The world `arm run` uses when none is given: the paper's case a, as
/// [`PAPER_A_TOML`] says, made from its values rather than read: a run on
/// the built-in world then never touches the TOML reader
/// (`tests::default_world_is_paper_a` compares the two).
pub fn default_world() -> World {
    World::new(
        31.0,
        vec![Object {
            name: "box".to_string(),
            shape: Shape::Box,
            direction_deg: 10.0,
            distance_mm: 320.0,
            width_mm: Some(60.0),
            depth_mm: Some(60.0),
            diameter_mm: None,
            height_mm: 137.0,
            platform_mm: 47.5,
            turn_deg: 0.0,
        }],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn boxes(first: (&str, f64), second: (&str, f64)) -> String {
        let obj = |(name, w): (&str, f64)| {
            format!(
                "[[object]]\nname = \"{name}\"\nshape = \"box\"\nwidth_mm = {w}\ndepth_mm = {w}\nheight_mm = 30.0\ndistance_mm = 300.0\ndirection_deg = 0.0\n"
            )
        };
        format!("temperature_c = 20.0\n\n{}\n{}", obj(first), obj(second))
    }

    #[test]
    fn an_object_enclosing_another_is_refused_in_either_order() {
        for text in [
            boxes(("small", 20.0), ("big", 200.0)),
            boxes(("big", 200.0), ("small", 20.0)),
        ] {
            let e = World::from_toml(&text).unwrap_err();
            assert!(
                e.message.contains("objects may not overlap"),
                "{}",
                e.message
            );
        }
    }

    #[test]
    fn the_grid_visits_every_meeting_pair_once() {
        // Boxes of sizes from 0.1 to 1000 (a few huge), against all pairs.
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let boxes: Vec<[f64; 4]> = (0..400)
            .map(|i| {
                let (x, y) = (rnd() * 2000.0 - 1000.0, rnd() * 2000.0 - 1000.0);
                let w = if i % 50 == 0 {
                    1000.0
                } else {
                    0.1 + rnd() * 60.0
                };
                let h = w * (0.2 + rnd());
                [x, x + w, y, y + h]
            })
            .collect();
        let mut seen = std::collections::HashMap::new();
        meeting_pairs(&boxes, |i, j| {
            *seen.entry((i.min(j), i.max(j))).or_insert(0) += 1
        });
        let mut want = 0;
        for i in 0..boxes.len() {
            for j in i + 1..boxes.len() {
                let (b, c) = (boxes[i], boxes[j]);
                if !(c[0] > b[1] || b[0] > c[1] || c[2] > b[3] || b[2] > c[3]) {
                    want += 1;
                    assert_eq!(seen.get(&(i, j)), Some(&1), "pair {i} {j}");
                }
            }
        }
        assert_eq!(seen.len(), want, "no pair that does not meet");
        assert!(want > 100, "the test has pairs to find: {want}");
    }

    #[test]
    fn the_first_overlap_in_the_file_is_named_whatever_the_places() {
        // c overlaps a (far to the left), b overlaps d: c is the first later object.
        let one = |name: &str, dir: f64| {
            format!(
                "[[object]]\nname = \"{name}\"\nshape = \"cylinder\"\ndirection_deg = {dir}\ndistance_mm = 300\ndiameter_mm = 60\nheight_mm = 100\n"
            )
        };
        let text = format!(
            "temperature_c = 20\n{}{}{}{}",
            one("a", 90.0),
            one("b", -90.0),
            one("c", 92.0),
            one("d", -92.0)
        );
        let e = World::from_toml(&text).unwrap_err();
        assert!(
            e.message.contains("`c`") && e.message.contains("inside `a`"),
            "{}",
            e.message
        );
    }

    #[test]
    fn a_world_has_an_object_limit() {
        let mut text = String::from("temperature_c = 20.0\n");
        for i in 0..=MAX_OBJECTS {
            text.push_str(&format!("[[object]]\nname = \"o{i}\"\nshape = \"box\"\nwidth_mm = 1.0\ndepth_mm = 1.0\nheight_mm = 1.0\ndistance_mm = {}\ndirection_deg = 0.0\n", 200 + 2 * i));
        }
        let e = World::from_toml(&text).unwrap_err();
        assert!(e.message.contains("the limit is"), "{}", e.message);
    }

    #[test]
    fn default_world_is_paper_a() {
        let w = default_world();
        // The file's world, value for value (bit for bit: `==` on f64 of
        // the same decimal), and it passes the file's checks.
        let file = World::from_toml(PAPER_A_TOML).unwrap();
        assert_eq!(
            (w.temperature_c, &w.objects),
            (file.temperature_c, &file.objects)
        );
        assert!(w.clone().validated().is_ok());
        assert_eq!(w.objects.len(), 1);
        let o = &w.objects[0];
        assert_eq!((o.direction_deg, o.distance_mm), (10.0, 320.0));
        assert_eq!((o.platform_mm, o.height_mm), (47.5, 137.0));
    }

    #[test]
    fn overlapping_objects_are_refused() {
        let one = |name: &str, dir: f64| {
            format!(
                "[[object]]\nname = \"{name}\"\nshape = \"cylinder\"\ndirection_deg = {dir}\ndistance_mm = 300\ndiameter_mm = 60\nheight_mm = 100\n"
            )
        };
        let text = format!("temperature_c = 20\n{}{}", one("a", 0.0), one("b", 5.0));
        let e = World::from_toml(&text).unwrap_err();
        assert!(e.message.contains("inside `a`"), "{}", e.message);
        let text = format!("temperature_c = 20\n{}{}", one("a", 0.0), one("b", 30.0));
        assert!(World::from_toml(&text).is_ok());
    }

    #[test]
    fn empty_world_is_valid() {
        let w = World::from_toml("temperature_c = 31.0\n").unwrap();
        assert!(w.objects.is_empty());
    }

    #[test]
    fn bad_key_is_located() {
        let text = "temperature_c = 20\n[[object]]\nname = \"a\"\nshape = \"box\"\ndirection_deg = 0\ndistance_mm = 300\nwidth_mm = -3\ndepth_mm = 40\nheight_mm = 100\n";
        let e = World::from_toml(text).unwrap_err();
        assert!(e.message.contains("width_mm"), "{}", e.message);
        let span = e.span.unwrap();
        // The value itself, as toml's spans have it.
        assert_eq!(&text[span], "-3");
        let e = World::from_toml("temperature_c = 20\ncolour = 1\n").unwrap_err();
        assert!(e.message.contains("colour"), "{}", e.message);
    }
}
