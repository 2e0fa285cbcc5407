//! hil-probe: a scripted host for testing the line protocol by hand or from
//! firmware/test.sh. It reads commands on standard input and prints every
//! line the board sends, so two boards (the firmware on simavr and `arm
//! board`) can be compared line for line:
//!
//! ```text
//! LINE 7 SENSE        framed with the right CRC
//! RAW 7 SENSE*0000    sent as written (a newline is added)
//! BYTES 300 x         300 bytes of `x`, then a newline
//! WAIT 50             print what arrives within 50 ms
//! UNTIL 41 BUSY 100   print what arrives until a line containing `41 BUSY 100` (10 s at most)
//! ```

use armscript::machine::protocol::crc16;
use std::ffi::CString;
use std::io::{BufRead, Write};
use std::time::{Duration, Instant};

fn open(path: &str) -> Result<i32, String> {
    let c = CString::new(path).map_err(|_| "a port path with a NUL byte".to_string())?;
    // SAFETY: opening a path we own the string of; termios on our own fd.
    unsafe {
        let fd = libc::open(c.as_ptr(), libc::O_RDWR | libc::O_NOCTTY | libc::O_NONBLOCK);
        if fd < 0 {
            return Err(format!(
                "cannot open {path}: {}",
                std::io::Error::last_os_error()
            ));
        }
        let mut t: libc::termios = std::mem::zeroed();
        if libc::tcgetattr(fd, &mut t) == 0 {
            libc::cfmakeraw(&mut t);
            libc::tcsetattr(fd, libc::TCSANOW, &t);
        }
        libc::tcflush(fd, libc::TCIOFLUSH);
        Ok(fd)
    }
}

fn send(fd: i32, bytes: &[u8]) {
    // SAFETY: writing from a live slice to our own fd.
    unsafe {
        libc::write(fd, bytes.as_ptr().cast(), bytes.len());
    }
}

/// Print the lines that arrive within `ms`, or until one contains `until`.
fn wait(fd: i32, ms: u64, until: Option<&str>, rx: &mut Vec<u8>, out: &mut impl Write) {
    let end = Instant::now() + Duration::from_millis(ms);
    let mut buf = [0u8; 512];
    while Instant::now() < end {
        // SAFETY: reading into a local buffer.
        let n = unsafe { libc::read(fd, buf.as_mut_ptr().cast(), buf.len()) };
        if n > 0 {
            rx.extend_from_slice(&buf[..n as usize]);
            while let Some(i) = rx.iter().position(|&b| b == b'\n') {
                let line: Vec<u8> = rx.drain(..=i).collect();
                let text = String::from_utf8_lossy(&line);
                let _ = writeln!(out, "{}", text.trim_end());
                if until.is_some_and(|u| text.contains(u)) {
                    return;
                }
            }
        } else {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

fn main() -> std::process::ExitCode {
    let Some(port) = std::env::args().nth(1) else {
        eprintln!("usage: hil-probe PORT < commands");
        return std::process::ExitCode::from(64);
    };
    let fd = match open(&port) {
        Ok(fd) => fd,
        Err(e) => {
            eprintln!("hil-probe: {e}");
            return std::process::ExitCode::from(74);
        }
    };
    let mut rx = Vec::new();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        let (cmd, rest) = line.split_once(' ').unwrap_or((line.as_str(), ""));
        match cmd {
            "LINE" => send(
                fd,
                format!("{rest}*{:04X}\n", crc16(rest.as_bytes())).as_bytes(),
            ),
            "RAW" => send(fd, format!("{rest}\n").as_bytes()),
            "BYTES" => {
                let (n, b) = rest.split_once(' ').unwrap_or((rest, "x"));
                let n: usize = n.parse().unwrap_or(0);
                let mut v = b
                    .as_bytes()
                    .iter()
                    .copied()
                    .cycle()
                    .take(n)
                    .collect::<Vec<u8>>();
                v.push(b'\n');
                send(fd, &v);
            }
            "WAIT" => wait(fd, rest.parse().unwrap_or(50), None, &mut rx, &mut out),
            "UNTIL" => wait(fd, 10_000, Some(rest), &mut rx, &mut out),
            "" => {}
            c if c.starts_with('#') => {}
            other => {
                eprintln!("hil-probe: unknown command `{other}`");
                return std::process::ExitCode::from(64);
            }
        }
    }
    std::process::ExitCode::SUCCESS
}
