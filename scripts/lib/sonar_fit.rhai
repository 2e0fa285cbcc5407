// Least squares for the ultrasonic sensor's calibration (docs/method.md §5.1): the
// paper fitted distance = 1.985 × count + 94.5 mm (at 31 °C) to echo counts
// taken at known distances.

/// The straight line y = slope · x + offset through (xs[i], ys[i]) by least
/// squares, with its residuals: #{ slope, offset, n, rms, max_residual }.
fn fit_line(xs, ys) {
    let n = xs.len();
    if n < 2 || ys.len() != n {
        throw `fit_line needs two or more (x, y) pairs, got ${n} x and ${ys.len()} y`;
    }
    let sx = 0.0;
    let sy = 0.0;
    let sxx = 0.0;
    let sxy = 0.0;
    for i in 0..n {
        let x = xs[i] * 1.0;
        let y = ys[i] * 1.0;
        sx += x;
        sy += y;
        sxx += x * x;
        sxy += x * y;
    }
    let den = n * sxx - sx * sx;
    if den == 0.0 {
        throw "fit_line: every x is the same, so no line fits";
    }
    let slope = (n * sxy - sx * sy) / den;
    let offset = (sy - slope * sx) / n;
    let ss = 0.0;
    let worst = 0.0;
    for i in 0..n {
        let r = ys[i] - (slope * xs[i] + offset);
        ss += r * r;
        worst = max(worst, abs(r));
    }
    #{ slope: slope, offset: offset, n: n, rms: sqrt(ss / n), max_residual: worst }
}

/// The largest |residual| of a fit over the points whose y lies in lo..=hi
/// (the paper: at most about 1.5 mm over 175–500 mm, more at both ends).
fn max_residual_within(fit, xs, ys, lo, hi) {
    let worst = 0.0;
    for i in 0..xs.len() {
        if ys[i] >= lo && ys[i] <= hi {
            worst = max(worst, abs(ys[i] - (fit.slope * xs[i] + fit.offset)));
        }
    }
    worst
}

/// The paper's calibration: distance from the sensor (mm) against the echo
/// count, from readings taken at known distances.
fn calibrate(counts, distances_mm) {
    fit_line(counts, distances_mm)
}
