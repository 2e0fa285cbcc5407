//! Analysis of a sweep's angle→distance profile (method.md §4 steps 1–3):
//! the nearest reading, and the edges of the object it belongs to, where the
//! profile jumps away from the nearest face or loses its echo.

use super::value::Value;

/// A reading farther than this beyond its neighbour ends the object, mm.
pub const EDGE_JUMP_MM: f64 = 25.0;

fn num(m: &Value, k: &str) -> Option<f64> {
    match m {
        Value::Map(m) => match m.get(k) {
            Some(Value::Num(n)) => Some(*n),
            _ => None,
        },
        _ => None,
    }
}

/// Build the sweep result from the `range` maps taken at each angle.
pub fn analyse(readings: Vec<Value>) -> Value {
    let pts: Vec<(f64, Option<f64>)> = readings
        .iter()
        .map(|r| (num(r, "direction").unwrap_or(0.0), num(r, "distance")))
        .collect();
    let profile = Value::list(
        readings
            .iter()
            .map(|r| {
                Value::map([
                    ("angle", Value::Num(num(r, "direction").unwrap_or(0.0))),
                    (
                        "distance",
                        num(r, "distance").map_or(Value::Nil, Value::Num),
                    ),
                    ("count", num(r, "count").map_or(Value::Nil, Value::Num)),
                ])
            })
            .collect(),
    );
    let nearest = pts
        .iter()
        .enumerate()
        .filter_map(|(i, (_, d))| d.map(|d| (i, d)))
        .min_by(|a, b| a.1.total_cmp(&b.1));
    let Some((ni, nd)) = nearest else {
        return Value::map([("found", Value::Bool(false)), ("profile", profile)]);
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
    let (a_lo, a_hi) = (pts[lo].0, pts[hi].0);
    let (left, right) = if a_lo <= a_hi {
        (a_lo, a_hi)
    } else {
        (a_hi, a_lo)
    };
    Value::map([
        ("found", Value::Bool(true)),
        ("profile", profile),
        ("nearest_direction", Value::Num(pts[ni].0)),
        ("nearest_distance", Value::Num(nd)),
        ("left_edge", Value::Num(left)),
        ("right_edge", Value::Num(right)),
        ("centre", Value::Num((left + right) / 2.0)),
        ("readings", Value::Num((hi - lo + 1) as f64)),
    ])
}
