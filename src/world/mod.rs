//! World files (TOML): the air temperature and the objects on the floor
//! around the arm. Parsing and validation live here; errors name the key and
//! its line. The simulator senses the world through [`crate::machine::sim::Environment`].

use serde::Deserialize;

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
}

impl Object {
    /// Height of the object's top above the floor.
    pub fn top_mm(&self) -> f64 {
        self.platform_mm + self.height_mm
    }
}

/// A world.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    pub temperature_c: f64,
    #[serde(default, rename = "object")]
    pub objects: Vec<Object>,
}

impl Default for World {
    fn default() -> Self {
        World {
            temperature_c: 31.0,
            objects: vec![],
        }
    }
}

/// A world file that could not be used: message, and the byte span of the key.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{message}")]
pub struct WorldError {
    pub message: String,
    pub span: Option<std::ops::Range<usize>>,
}

impl World {
    /// Parse and validate a world file.
    pub fn from_toml(text: &str) -> Result<World, WorldError> {
        let w: World = toml::from_str(text).map_err(|e| WorldError {
            message: e.message().trim().to_string(),
            span: e.span(),
        })?;
        w.validate(text)?;
        Ok(w)
    }

    fn validate(&self, text: &str) -> Result<(), WorldError> {
        // Point at the `[[object]]` table a bad value is in, by its index.
        let table_span = |i: usize| {
            let mut n = 0;
            let mut off = 0;
            for line in text.split_inclusive('\n') {
                if line.trim_start().starts_with("[[object]]") {
                    if n == i {
                        return Some(off..off + line.trim_end().len());
                    }
                    n += 1;
                }
                off += line.len();
            }
            None
        };
        let key_span = |i: usize, key: &str| {
            let t = table_span(i)?;
            let rest = &text[t.end..];
            let stop = rest.find("[[").unwrap_or(rest.len());
            let mut off = t.end;
            for line in rest[..stop].split_inclusive('\n') {
                let trimmed = line.trim_start();
                if trimmed.starts_with(key) && trimmed[key.len()..].trim_start().starts_with('=') {
                    let start = off + (line.len() - trimmed.len());
                    return Some(start..start + line.trim().len());
                }
                off += line.len();
            }
            Some(t)
        };
        if !(-40.0..=60.0).contains(&self.temperature_c) {
            return Err(WorldError {
                message: format!(
                    "`temperature_c` = {} is outside -40…60 °C",
                    self.temperature_c
                ),
                span: text.find("temperature_c").map(|s| s..s + 13),
            });
        }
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
                }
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
            if self.objects[..i].iter().any(|p| p.name == o.name) {
                return Err(bad("name", "is used twice".into()));
            }
        }
        Ok(())
    }
}

impl crate::machine::sim::Environment for World {
    fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }
    fn sense(
        &self,
        _: &crate::kinematics::Arm,
        _: &crate::kinematics::Steps,
    ) -> crate::machine::Sensors {
        crate::machine::Sensors::default()
    }
    fn collision(
        &self,
        _: &crate::kinematics::Arm,
        _: &crate::kinematics::Steps,
    ) -> Option<String> {
        None
    }
    fn echo_mm(&self, _: &crate::kinematics::Arm, _: &crate::kinematics::Steps) -> Option<f64> {
        None
    }
    fn temperature_c(&self) -> f64 {
        self.temperature_c
    }
    fn held(&self, _: &crate::kinematics::Arm, _: &crate::kinematics::Steps) -> Option<String> {
        None
    }
}

/// The world `arm run` uses when none is given.
pub fn default_world() -> World {
    World::default()
}

#[cfg(test)]
mod tests {
    use super::*;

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
        assert_eq!(&text[span], "width_mm = -3");
        let e = World::from_toml("temperature_c = 20\ncolour = 1\n").unwrap_err();
        assert!(e.message.contains("colour"), "{}", e.message);
    }
}
