// Edge finding over a sweep profile (docs/method.md §6.2, steps 2 and 3), in Rhai.
//
// A profile is what `sweep … -> s` gives in `s.profile`: an array of maps
// #{ angle, distance, count }, one per waist angle, where `distance` (mm from
// the waist axis) is () when there was no echo.

/// Is there an echo in this reading?
fn has_echo(reading) {
    type_of(reading.distance) != "()"
}

/// Do readings i and j lie on the same surface: both echo, and their
/// distances differ by at most jump_mm?
fn same_surface(profile, i, j, jump_mm) {
    let a = profile[i];
    let b = profile[j];
    has_echo(a) && has_echo(b) && abs(a.distance - b.distance) <= jump_mm
}

/// The angle of an edge: halfway between the last reading on the object
/// (`on`) and the first one off it (`off`); the profile only says that the
/// edge lies between them. At the end of the sweep, the last reading.
fn edge_angle(profile, on, off) {
    if off < 0 || off >= profile.len() {
        profile[on].angle
    } else {
        (profile[on].angle + profile[off].angle) / 2.0
    }
}

/// The object nearest the sensor in a profile and its two edges. The
/// object is the run of readings around the nearest one whose distances
/// change by at most `jump_mm` from one reading to the next.
///
/// Returns #{ found, left, right, centre, width_deg, nearest_direction,
/// nearest_distance, readings }; only `found` (false) when nothing echoed.
fn find_edges(profile, jump_mm) {
    let n = profile.len();
    let near = -1;
    for i in 0..n {
        if has_echo(profile[i]) && (near < 0 || profile[i].distance < profile[near].distance) {
            near = i;
        }
    }
    if near < 0 {
        return #{ found: false };
    }
    let lo = near;
    while lo > 0 && same_surface(profile, lo - 1, lo, jump_mm) {
        lo -= 1;
    }
    let hi = near;
    while hi + 1 < n && same_surface(profile, hi + 1, hi, jump_mm) {
        hi += 1;
    }
    let a = edge_angle(profile, lo, lo - 1);
    let b = edge_angle(profile, hi, hi + 1);
    let left = min(a, b);
    let right = max(a, b);
    #{
        found: true,
        left: left,
        right: right,
        centre: (left + right) / 2.0,
        width_deg: right - left,
        nearest_direction: profile[near].angle,
        nearest_distance: profile[near].distance,
        readings: hi - lo + 1,
    }
}
