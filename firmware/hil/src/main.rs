//! arm-hil: the unmodified armscript firmware image running on simavr, with
//! its UART on a pty for `arm run --port` and its pins wired to armscript's
//! world model: every STEP edge (with the DIR lines through the 74HC595)
//! moves the simulated arm, the beam and switch pins follow the world at
//! the new counters, the echo reaches the capture pin after the time of
//! flight in simulated cycles, and the emergency-stop input can be opened.
//!
//! Simulated time stops while the firmware sleeps with nothing to do but
//! wait for the host, so in protocol version 1 a host's lines always arrive
//! at the same simulated moment: the same script and world give the same
//! lines every time. In version 2 the board runs while the host prepares the
//! next commands, so where the host's lines fall depends on its speed; the
//! motions and how each ends do not.
//!
//! Every tick is checked against the host's interpolation, following the
//! motions queued on the board, and the gap between a motion's last step and
//! the next one's first is measured in cycles (`gaps …`, `gaps-next …`).
//!
//! Signals: SIGUSR1 opens (then closes again) the emergency-stop input,
//! SIGUSR2 presses the reset button, SIGINT/SIGTERM stop and print the
//! summary (`counters …`, `held …`, interrupt timings, the gaps).

mod link;
mod model;
mod sim;

use link::Link;
use model::Model;
use sim::{Avr, Events, HZ};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::time::{Duration, Instant};

const USAGE: &str = "usage: arm-hil --firmware ELF --link PATH [--world W.toml] [--profile P.toml] \
                     [--transcript FILE] [--pace F] [--switches M:POS:DIR,...] [--start C1,...,C6] \
                     [--stall M:AFTER] [--fine-pace]\n\
                     --pace F: at most F simulated seconds per second (default: as fast as it goes)\n\
                     --fine-pace: at --pace, quarter-millisecond slices, the host's bytes fed \
                     the moment they come, and a board behind the wall clock catches up at \
                     most twice as fast (default: millisecond slices, and as fast as it goes)\n\
                     --switches: homing switches on the chain (ADC6): motor M's is pressed while its \
                     counter is at or beyond POS in direction DIR (1 or -1)\n\
                     --start: the motors' counters at the start (the firmware's are 0)\n\
                     --stall: motor M stalls once it has made AFTER steps of one motion the host \
                     asked for: its steps move nothing and the chain (ADC6, a driver's DIAG line) \
                     goes high until that motion ends";

struct Args {
    firmware: PathBuf,
    link: PathBuf,
    world: Option<PathBuf>,
    profile: Option<PathBuf>,
    transcript: Option<PathBuf>,
    pace: Option<f64>,
    switches: Vec<(usize, i64, i64)>,
    start: [i64; 6],
    /// Motor index and steps of one asked motion before it stalls.
    stall: Option<(usize, u64)>,
    /// `--fine-pace`.
    fine: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args_os().skip(1);
    let (mut firmware, mut link, mut world, mut profile, mut transcript, mut pace, mut switches) =
        (None, None, None, None, None, None, None);
    let (mut start, mut stall, mut fine) = (None, None, false);
    while let Some(a) = it.next() {
        let a = a.to_string_lossy().into_owned();
        if a == "-h" || a == "--help" {
            println!("{USAGE}");
            std::process::exit(0);
        }
        if a == "--fine-pace" {
            fine = true;
            continue;
        }
        let slot = match a.as_str() {
            "--firmware" => &mut firmware,
            "--link" => &mut link,
            "--world" => &mut world,
            "--profile" => &mut profile,
            "--transcript" => &mut transcript,
            "--pace" => &mut pace,
            "--switches" => &mut switches,
            "--start" => &mut start,
            "--stall" => &mut stall,
            _ => return Err(format!("unknown argument `{a}`")),
        };
        let v = it.next().ok_or_else(|| format!("{a} needs a value"))?;
        *slot = Some(PathBuf::from(v));
    }
    let pace = match pace {
        None => None,
        Some(p) => Some(
            p.to_str()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("--pace {}: expected a positive number", p.display()))?,
        ),
    };
    let switches = match switches {
        None => Vec::new(),
        Some(v) => v
            .to_string_lossy()
            .split(',')
            .map(|w| {
                let f: Vec<&str> = w.split(':').collect();
                match f.as_slice() {
                    [m, p, d] => match (m.parse::<usize>(), p.parse::<i64>(), d.parse::<i64>()) {
                        (Ok(m), Ok(p), Ok(d)) if (1..=6).contains(&m) && (d == 1 || d == -1) => {
                            Ok((m - 1, p, d))
                        }
                        _ => Err(format!("--switches: `{w}` is not M:POS:DIR")),
                    },
                    _ => Err(format!("--switches: `{w}` is not M:POS:DIR")),
                }
            })
            .collect::<Result<Vec<_>, String>>()?,
    };
    let start = match start {
        None => [0; 6],
        Some(v) => {
            let c: Vec<i64> = v
                .to_string_lossy()
                .split(',')
                .map(|w| w.trim().parse::<i64>())
                .collect::<Result<_, _>>()
                .map_err(|_| format!("--start {}: expected six integers", v.display()))?;
            c.try_into()
                .map_err(|_| format!("--start {}: expected six integers", v.display()))?
        }
    };
    let stall = match stall {
        None => None,
        Some(v) => {
            let t = v.to_string_lossy().into_owned();
            match t
                .split_once(':')
                .map(|(m, a)| (m.parse::<usize>(), a.parse::<u64>()))
            {
                Some((Ok(m), Ok(a))) if (1..=6).contains(&m) && a >= 1 => Some((m - 1, a)),
                _ => {
                    return Err(format!(
                        "--stall {t}: expected M:AFTER, M 1…6, AFTER 1 or more"
                    ));
                }
            }
        }
    };
    Ok(Args {
        fine,
        start,
        stall,
        switches,
        pace,
        firmware: firmware.ok_or("--firmware ELF is required")?,
        link: link.ok_or("--link PATH is required")?,
        world,
        profile,
        transcript,
    })
}

static STOP: AtomicBool = AtomicBool::new(false);
static ESTOP_TOGGLES: AtomicU32 = AtomicU32::new(0);
static RESET_PRESSES: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_signal(sig: libc::c_int) {
    match sig {
        libc::SIGUSR1 => {
            ESTOP_TOGGLES.fetch_add(1, Ordering::Relaxed);
        }
        libc::SIGUSR2 => {
            RESET_PRESSES.fetch_add(1, Ordering::Relaxed);
        }
        _ => STOP.store(true, Ordering::Relaxed),
    }
}

fn install_signals() {
    for sig in [libc::SIGINT, libc::SIGTERM, libc::SIGUSR1, libc::SIGUSR2] {
        // SAFETY: the handler only touches atomics, which is signal-safe.
        unsafe {
            let mut sa: libc::sigaction = std::mem::zeroed();
            sa.sa_sigaction = on_signal as *const () as usize;
            sa.sa_flags = libc::SA_RESTART;
            libc::sigemptyset(&mut sa.sa_mask);
            libc::sigaction(sig, &sa, std::ptr::null_mut());
        }
    }
}

/// Lines as they pass, for `--transcript`: `cycle > line` from the host,
/// `cycle < line` from the board.
struct Transcript {
    out: Option<std::io::BufWriter<std::fs::File>>,
    partial: [Vec<u8>; 2],
    /// Whole lines from the host since they were last taken.
    host_lines: Vec<String>,
    /// Whole lines from the board since they were last taken.
    board_lines: Vec<String>,
}

impl Transcript {
    fn add(&mut self, dir: usize, bytes: &[u8], cycle: u64) {
        for &b in bytes {
            if b == b'\n' {
                let line = std::mem::take(&mut self.partial[dir]);
                let text = String::from_utf8_lossy(&line).trim_end().to_string();
                if let Some(out) = &mut self.out {
                    let arrow = if dir == 0 { '>' } else { '<' };
                    let _ = writeln!(out, "{cycle} {arrow} {text}");
                }
                if dir == 0 {
                    self.host_lines.push(text);
                } else {
                    self.board_lines.push(text);
                }
            } else if self.partial[dir].len() < 1024 {
                self.partial[dir].push(b);
            }
        }
        if let Some(out) = &mut self.out {
            let _ = out.flush();
        }
    }

    /// A reset cuts the board's line short: what came before is one line.
    fn cut(&mut self, cycle: u64) {
        if !self.partial[1].is_empty() {
            self.add(1, b"\n", cycle);
        }
    }
}

/// The firmware times its count from the burst's start, one half-period of
/// the 40 kHz (200 cycles) before the first OC2B toggle the harness sees;
/// the echo comes in the middle of its 10 µs count (160 cycles), so the
/// firmware's timer must be right to half a count.
fn echo_cycle(first_toggle: u64, count: u32) -> u64 {
    (first_toggle + count as u64 * 160 + 80).saturating_sub(200)
}

/// The motion whose ticks are being checked.
struct Running {
    seq: u16,
    start: [i64; 6],
    steps: [i64; 6],
    t: u64,
    n: u64,
    /// Cycles a step period: the firmware's OCR1A + 1 counts of 8 cycles.
    period: u64,
}

/// The step period of a speed setting, in cycles, as the firmware sets it.
fn period_cycles(speed: u32) -> u64 {
    let p = 20_000 / speed.max(1) as u64;
    let ocr = if p > 40 { p - 1 } else { 39 };
    (ocr + 1) * 8
}

/// At `--pace F`: a board behind the wall clock catches up at most this
/// many times F.
const CATCH_UP: f64 = 2.0;

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("arm-hil: {e}\n{USAGE}");
            return ExitCode::from(64);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("arm-hil: {e}");
            ExitCode::from(70)
        }
    }
}

fn run(args: Args) -> Result<(), String> {
    let mut model = Model::load(args.world.as_deref(), args.profile.as_deref())?;
    // The internal sensor reads about 1 mV/°C (314 mV at 25 °C).
    let temp_mv = (289.0 + model.temperature_c()).round().max(0.0) as u32;
    let mut avr = Avr::load(&args.firmware, temp_mv)?;
    let mut transcript = Transcript {
        out: match &args.transcript {
            Some(p) => Some(std::io::BufWriter::new(
                std::fs::File::create(p)
                    .map_err(|e| format!("cannot write {}: {e}", p.display()))?,
            )),
            None => None,
        },
        partial: [Vec::new(), Vec::new()],
        host_lines: Vec::new(),
        board_lines: Vec::new(),
    };
    install_signals();
    let mut estop = false;
    avr.set_counters(args.start);
    model.set_counters(args.start);
    avr.set_inputs(model.sensor_bits(), estop);
    let pressed = |c: &[i64; 6]| args.switches.iter().any(|&(m, p, d)| (c[m] - p) * d >= 0);
    avr.set_switch(pressed(&args.start));
    // --stall: armed until it strikes once; then the motor's edges move
    // nothing and the chain stays high until that motion ends.
    let mut stall_armed = args.stall;
    let mut stalling = false;
    // A HOME cycle runs (its number), so its ticks are not "unasked".
    let mut homing: Option<u16> = None;
    let mut homing_ticks = 0u64;

    // Boot before the link exists: the BOOT line waits in the pty for the
    // first host, which discards it when it opens the port.
    let mut boot_out = Vec::new();
    let boot_limit = avr.cycle() + 2 * HZ;
    loop {
        let ev = avr.run(HZ / 100);
        boot_out.extend(avr.take_tx());
        if ev.has(Events::CRASH) {
            return Err("the firmware crashed while starting".into());
        }
        if ev.has(Events::IDLE) {
            break;
        }
        if avr.cycle() > boot_limit {
            return Err(
                "the firmware did not settle within 2 simulated seconds of starting".into(),
            );
        }
    }
    let mut link = Link::create(&args.link).map_err(|e| format!("{}: {e}", args.link.display()))?;
    transcript.add(1, &boot_out, avr.cycle());
    link.write(&boot_out);
    println!("link {} -> {}", args.link.display(), link.device());
    eprintln!(
        "arm-hil: {} on simavr, its UART on {}; SIGUSR1 toggles the emergency stop, SIGUSR2 resets, Ctrl-C stops",
        args.firmware.display(),
        args.link.display()
    );
    let _ = std::io::stdout().flush();

    let mut idle = true;
    let mut pending: Vec<u8> = Vec::new();
    let mut last_read = 0u64;
    let mut last_clear = Instant::now();
    let mut collisions = 0u64;
    let mut first_collision: Option<String> = None;
    let mut last_counters = avr.counters();
    // Every tick is checked against the host's interpolation: the motions
    // asked for, in order (version 2 queues them), each from where the one
    // before ended; a motion ended early drops what was queued behind it.
    let mut asked: std::collections::VecDeque<model::Asked> = Default::default();
    let mut motion: Option<Running> = None;
    // The numbers of the latest motions asked, to recognise resends: the
    // board's window holds 4, a host resends within it.
    const SEEN: usize = 16;
    let mut seen: std::collections::VecDeque<u16> = Default::default();
    // The gaps between a motion's last step and the first of the one queued
    // behind it (a Q), in cycles and in step periods.
    let (mut gaps, mut gap_max, mut gap_periods) = (0u64, 0u64, 0f64);
    let mut last_tick: Option<(u64, u64)> = None; // cycle, period of the motion
    // The same for any motion the host sent right after one that made all
    // its steps (no other command between): version 1's round trips too.
    let (mut next_gaps, mut next_max, mut next_periods) = (0u64, 0u64, 0f64);
    let mut other_since = false;
    let (mut ticks_checked, mut ticks_off, mut ticks_unasked) = (0u64, 0u64, 0u64);
    let started = Instant::now();
    let mut waited = Duration::ZERO;
    // --pace: simulated time is held to F × the wall time since the board
    // last left idle (tests that act mid-motion need the motion to last).
    let mut paced_from: Option<(Instant, u64)> = None;
    // With --fine-pace the board runs in slices of a quarter millisecond
    // (the host's bytes fed that often); otherwise of a millisecond.
    let slice = if args.pace.is_some() && args.fine {
        HZ / 4000
    } else {
        HZ / 1000
    };
    let mut woke = false;
    // At --pace: when the last slice began (wall clock, cycle).
    let mut last_slice: Option<(Instant, u64)> = None;
    while !STOP.load(Ordering::Relaxed) {
        if ESTOP_TOGGLES.swap(0, Ordering::Relaxed) % 2 == 1 {
            estop = !estop;
            eprintln!(
                "arm-hil: emergency stop {}",
                if estop {
                    "OPEN (pressed)"
                } else {
                    "closed (released)"
                }
            );
            avr.set_inputs(model.sensor_bits(), estop);
            idle = false;
        }
        if RESET_PRESSES.swap(0, Ordering::Relaxed) > 0 {
            eprintln!("arm-hil: reset button pressed");
            avr.reset_pin();
            transcript.cut(avr.cycle());
            motion = None;
            asked.clear();
            seen.clear();
            avr.set_inputs(model.sensor_bits(), estop);
            idle = false;
        }
        if last_clear.elapsed() >= Duration::from_millis(100) {
            link.clear_exclusive();
            last_clear = Instant::now();
        }
        // The host's bytes are looked for every slice (and at once when the
        // pacing's wait ends on them).
        if idle || woke || avr.cycle() - last_read >= slice {
            woke = false;
            last_read = avr.cycle();
            let got = link.read().map_err(|e| format!("the pty: {e}"))?;
            if !got.is_empty() {
                transcript.add(0, &got, avr.cycle());
                pending.extend(got);
                for line in std::mem::take(&mut transcript.host_lines) {
                    match model::motion_of(&line) {
                        // A resend (the same number again, of any of the
                        // motions the board may still hold) asks nothing new.
                        Some(m) if !seen.contains(&m[0].seq) => {
                            if seen.len() == SEEN {
                                seen.pop_front();
                            }
                            seen.push_back(m[0].seq);
                            asked.extend(m);
                        }
                        Some(_) => {}
                        None => {
                            // A new session numbers afresh.
                            if model::is_hello(&line) {
                                seen.clear();
                            }
                            if let Some(seq) = model::home_of(&line) {
                                homing = Some(seq);
                            }
                            other_since = true;
                        }
                    }
                }
            }
        }
        if !pending.is_empty() {
            let n = avr.push_rx(&pending);
            pending.drain(..n);
            idle = false;
        }
        if let Some(f) = args.pace {
            if idle {
                (paced_from, last_slice) = (None, None);
            } else {
                let (t0, c0) = *paced_from.get_or_insert((Instant::now(), avr.cycle()));
                let ahead = (avr.cycle() - c0) as f64 / HZ as f64 - f * t0.elapsed().as_secs_f64();
                let (w0, cyc0) = last_slice.unwrap_or((Instant::now(), avr.cycle()));
                if ahead > 0.0 && !args.fine {
                    std::thread::sleep(Duration::from_secs_f64((ahead / f).min(0.01)));
                } else if ahead > 0.0 {
                    // Waiting for the wall clock, awake to the host: its
                    // bytes are fed at the moment they come.
                    woke = link.wait_for(Duration::from_secs_f64((ahead / f).min(0.01)));
                } else if args.fine {
                    // Behind the wall clock (the machine was busy): catch
                    // up, but at most CATCH_UP × F, not as fast as simavr
                    // goes (20 ×), which would make the host look that much
                    // slower than it is meanwhile.
                    let ran = (avr.cycle() - cyc0) as f64 / HZ as f64;
                    let wait = ran / (f * CATCH_UP) - w0.elapsed().as_secs_f64();
                    if wait > 0.0 {
                        woke = link.wait_for(Duration::from_secs_f64(wait.min(0.01)));
                    }
                }
                last_slice = Some((Instant::now(), avr.cycle()));
            }
        }
        if idle {
            let t = Instant::now();
            link.wait(20);
            waited += t.elapsed();
            continue;
        }
        let ev = avr.run(slice);
        if ev.has(Events::STEP) {
            let c = avr.counters();
            if c != last_counters {
                // A tick of the next motion once the current one has made all its ticks.
                if motion.as_ref().is_none_or(|m| m.t >= m.n) {
                    let chained = motion.is_some();
                    motion = None;
                    while let Some(a) = asked.pop_front() {
                        let n = armscript::machine::ticks(
                            &armscript::kinematics::Steps::from_slice(&a.steps),
                        );
                        if n == 0 {
                            continue;
                        }
                        if chained && let Some((at, period)) = last_tick {
                            let gap = avr.cycle() - at;
                            if a.after {
                                gaps += 1;
                                gap_max = gap_max.max(gap);
                                gap_periods = gap_periods.max(gap as f64 / period as f64);
                            }
                            if !other_since {
                                eprintln!(
                                    "arm-hil: gap before {}: {gap} cycles ({:.3} step periods) at cycle {}",
                                    a.seq,
                                    gap as f64 / period as f64,
                                    avr.cycle()
                                );
                                next_gaps += 1;
                                next_max = next_max.max(gap);
                                next_periods = next_periods.max(gap as f64 / period as f64);
                            }
                        }
                        other_since = false;
                        motion = Some(Running {
                            seq: a.seq,
                            start: last_counters,
                            steps: a.steps,
                            t: 0,
                            n,
                            period: period_cycles(a.speed),
                        });
                        break;
                    }
                }
                last_counters = c;
                match &mut motion {
                    Some(Running {
                        start,
                        steps,
                        t,
                        period,
                        ..
                    }) => {
                        *t += 1;
                        ticks_checked += 1;
                        if let Some((m, after)) = stall_armed
                            && (c[m] - start[m]).unsigned_abs() >= after
                        {
                            eprintln!("arm-hil: motor {} stalls at counter {}", m + 1, c[m]);
                            stall_armed = None;
                            stalling = true;
                            avr.freeze(1 << m);
                        }
                        last_tick = Some((avr.cycle(), *period));
                        let want = model::expected(start, steps, *t);
                        if want != c {
                            if ticks_off == 0 {
                                eprintln!(
                                    "arm-hil: tick {t} of {steps:?}: the motors are at {c:?}, \
                                     the interpolation says {want:?}"
                                );
                            }
                            ticks_off += 1;
                        }
                    }
                    None if homing.is_some() => homing_ticks += 1,
                    None => ticks_unasked += 1,
                }
                model.set_counters(c);
                avr.set_inputs(model.sensor_bits(), estop);
                avr.set_switch(stalling || pressed(&c));
                if let Some(what) = model.collision() {
                    collisions += 1;
                    if first_collision.is_none() {
                        eprintln!("arm-hil: at counters {c:?} {what}");
                        first_collision = Some(what);
                    }
                }
            }
        }
        // The stalled motion has ended: the motor moves again, DIAG drops.
        if stalling && !avr.stepping() {
            stalling = false;
            avr.freeze(0);
            let c = avr.counters();
            avr.set_switch(pressed(&c));
        }
        if ev.has(Events::RESET) {
            transcript.cut(avr.cycle());
            motion = None;
            asked.clear();
            seen.clear();
        }
        if ev.has(Events::TX) {
            let out = avr.take_tx();
            transcript.add(1, &out, avr.cycle());
            link.write(&out);
            for line in std::mem::take(&mut transcript.board_lines) {
                if homing.is_some_and(|h| model::answers(&line, h)) {
                    homing = None;
                }
                // A motion that ended early, or never ran: the queued ones behind it go too.
                if let Some((seq, false)) = model::end_of(&line) {
                    if motion.as_ref().is_some_and(|m| m.seq == seq) {
                        motion = None;
                        last_tick = None;
                        asked.clear();
                    } else if let Some(i) = asked.iter().position(|a| a.seq == seq) {
                        asked.truncate(i);
                    }
                }
            }
        }
        if ev.has(Events::BURST)
            && let Some(count) = model.echo_count()
        {
            avr.echo_at(echo_cycle(avr.burst_cycle(), count));
        }
        if ev.has(Events::RESET) {
            eprintln!("arm-hil: the board restarted (cycle {})", avr.cycle());
            avr.set_inputs(model.sensor_bits(), estop);
        }
        if ev.has(Events::CRASH) {
            return Err(format!("the firmware crashed at cycle {}", avr.cycle()));
        }
        idle = ev.has(Events::IDLE);
    }

    let c = avr.counters();
    model.set_counters(c);
    let mut out = String::new();
    let w = |v: &[i64; 6]| v.map(|x| x.to_string()).join(" ");
    out.push_str(&format!("counters {}\n", w(&c)));
    out.push_str(&format!(
        "held {}\n",
        model.held().unwrap_or_else(|| "-".into())
    ));
    let secs = avr.cycle() as f64 / HZ as f64;
    out.push_str(&format!(
        "cycles {} ({secs:.3} simulated s in {:.3} s, {:.3} s of them waiting for the host)\n",
        avr.cycle(),
        started.elapsed().as_secs_f64(),
        waited.as_secs_f64()
    ));
    out.push_str(&format!(
        "resets {} collisions {collisions}\n",
        avr.resets()
    ));
    out.push_str(&format!(
        "ticks {ticks_checked} checked against the interpolation, {ticks_off} off, \
         {ticks_unasked} unasked\n"
    ));
    out.push_str(&format!("homing {homing_ticks} ticks of HOME cycles\n"));
    out.push_str(&format!(
        "overruns {} received frames lost (DOR0: the FIFO and the shift register full)\n",
        avr.overruns()
    ));
    out.push_str(&format!(
        "gaps {gaps} between a motion's last step and the first of the one queued behind it: \
         max {gap_max} cycles, {gap_periods:.3} step periods\n"
    ));
    out.push_str(&format!(
        "gaps-next {next_gaps} between a motion's last step and the first of the next one sent \
         with no other command between: max {next_max} cycles, {next_periods:.3} step periods\n"
    ));
    let (runs, sleeps) = avr.runs();
    out.push_str(&format!("instructions {} sleeps {sleeps}\n", runs - sleeps));
    for (vec, name) in sim::VECTORS {
        let (max, n) = avr.isr_max(vec);
        out.push_str(&format!("isr {name}: max {max} cycles over {n} runs\n"));
    }
    let [high, low, setup, stops, lat, permille, ticks] = avr.timing();
    out.push_str(&format!(
        "pulses STEP high min {high} cycles ({:.2} us), low min {low} ({:.2} us), \
         DIR set-up min {setup} ({:.2} us)\n",
        high as f64 / 16.0,
        low as f64 / 16.0,
        setup as f64 / 16.0
    ));
    out.push_str(&format!(
        "stop-latency {stops} stops: max {lat} cycles ({:.2} us), {:.3} step periods, \
         {ticks} ticks meanwhile\n",
        lat as f64 / 16.0,
        permille as f64 / 1000.0
    ));
    let (lo, hi, span, edges) = avr.step_intervals();
    out.push_str(&format!("step-interval M1 min {lo} max {hi} cycles\n"));
    let mean = if edges > 1 {
        span as f64 / (edges - 1) as f64
    } else {
        0.0
    };
    out.push_str(&format!(
        "step-edges M1 {edges} first-to-last {span} cycles (mean {mean:.2})\n"
    ));
    print!("{out}");
    let _ = std::io::stdout().flush();
    Ok(())
}
