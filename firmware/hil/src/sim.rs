//! The simulated chip: safe wrappers around shim.c, which owns the simavr
//! core. Declarations are written by hand rather than with bindgen: the
//! shim's interface is a dozen functions over plain integers and byte
//! buffers, and bindgen would need libclang for what fits on one screen.

use std::ffi::{CString, c_char};
use std::path::Path;

#[repr(C)]
struct Hil {
    _private: [u8; 0],
}

unsafe extern "C" {
    fn hil_new(elf: *const c_char, temp_mv: u32, err: *mut c_char, errlen: usize) -> *mut Hil;
    fn hil_free(h: *mut Hil);
    fn hil_run(h: *mut Hil, budget: u64) -> u32;
    fn hil_cycle(h: *const Hil) -> u64;
    fn hil_counters(h: *const Hil, out: *mut i64);
    fn hil_take_tx(h: *mut Hil, buf: *mut u8, cap: u32) -> u32;
    fn hil_push_rx(h: *mut Hil, buf: *const u8, n: u32) -> u32;
    fn hil_set_inputs(h: *mut Hil, bits: u8, estop_open: u8);
    fn hil_burst_cycle(h: *const Hil) -> u64;
    fn hil_echo_at(h: *mut Hil, cycle: u64);
    fn hil_reset_pin(h: *mut Hil);
    fn hil_isr_max(h: *const Hil, vec: u32, count: *mut u64) -> u32;
    fn hil_step_intervals(
        h: *const Hil,
        min: *mut u32,
        max: *mut u32,
        span: *mut u64,
        edges: *mut u64,
    );
    fn hil_resets(h: *const Hil) -> u64;
    fn hil_timing(h: *const Hil, out: *mut u64);
    fn hil_set_switch(h: *mut Hil, pressed: u8);
    fn hil_runs(h: *const Hil, runs: *mut u64, sleeping: *mut u64);
    fn hil_set_counters(h: *mut Hil, c: *const i64);
    fn hil_freeze(h: *mut Hil, mask: u8);
    fn hil_stepping(h: *const Hil) -> u8;
    fn hil_overruns(h: *const Hil) -> u64;
}

/// What a run of the core stopped for (several may be set).
#[derive(Debug, Clone, Copy, Default)]
pub struct Events(pub u32);

impl Events {
    pub const STEP: u32 = 1;
    pub const TX: u32 = 2;
    pub const BURST: u32 = 4;
    pub const RESET: u32 = 8;
    pub const IDLE: u32 = 16;
    pub const CRASH: u32 = 32;

    pub fn has(self, bit: u32) -> bool {
        self.0 & bit != 0
    }
}

/// The clock of the board: 16 MHz.
pub const HZ: u64 = 16_000_000;

/// The ATmega328P's interrupt vectors the firmware uses, for the timing report.
pub const VECTORS: [(u32, &str); 5] = [
    (1, "INT0 (emergency stop)"),
    (11, "TIMER1_COMPA (step)"),
    (14, "TIMER0_COMPA (1 ms clock)"),
    (18, "USART_RX"),
    (19, "USART_UDRE"),
];

pub struct Avr {
    h: *mut Hil,
}

impl Avr {
    /// Load an ELF image into a fresh ATmega328P at 16 MHz; `temp_mv` is
    /// what its internal temperature sensor reads.
    pub fn load(elf: &Path, temp_mv: u32) -> Result<Avr, String> {
        let path = CString::new(elf.as_os_str().as_encoded_bytes())
            .map_err(|_| format!("{}: a path with a NUL byte", elf.display()))?;
        let mut err = [0 as c_char; 256];
        // SAFETY: both strings are NUL-terminated and outlive the call.
        let h = unsafe { hil_new(path.as_ptr(), temp_mv, err.as_mut_ptr(), err.len()) };
        if h.is_null() {
            // SAFETY: the shim wrote a NUL-terminated message into `err`.
            let msg = unsafe { std::ffi::CStr::from_ptr(err.as_ptr()) };
            return Err(msg.to_string_lossy().into_owned());
        }
        Ok(Avr { h })
    }

    /// Run until something happens or `budget` cycles have passed.
    pub fn run(&mut self, budget: u64) -> Events {
        // SAFETY: `h` is valid for `self`'s life (here and below).
        Events(unsafe { hil_run(self.h, budget) })
    }

    pub fn cycle(&self) -> u64 {
        unsafe { hil_cycle(self.h) }
    }

    /// The six motors' positions: every STEP edge made with the drivers on.
    pub fn counters(&self) -> [i64; 6] {
        let mut c = [0i64; 6];
        unsafe { hil_counters(self.h, c.as_mut_ptr()) };
        c
    }

    /// Bytes the firmware has sent since the last call.
    pub fn take_tx(&mut self) -> Vec<u8> {
        let mut buf = vec![0u8; 4096];
        let n = unsafe { hil_take_tx(self.h, buf.as_mut_ptr(), buf.len() as u32) };
        buf.truncate(n as usize);
        buf
    }

    /// Queue bytes for the firmware's receiver (fed at the line rate);
    /// how many fitted.
    pub fn push_rx(&mut self, bytes: &[u8]) -> usize {
        unsafe { hil_push_rx(self.h, bytes.as_ptr(), bytes.len() as u32) as usize }
    }

    /// The sensor pins (the protocol's bits) and the emergency-stop input.
    pub fn set_inputs(&mut self, bits: u8, estop_open: bool) {
        unsafe { hil_set_inputs(self.h, bits, estop_open as u8) }
    }

    /// When the last ultrasonic burst began.
    pub fn burst_cycle(&self) -> u64 {
        unsafe { hil_burst_cycle(self.h) }
    }

    pub fn echo_at(&mut self, cycle: u64) {
        unsafe { hil_echo_at(self.h, cycle) }
    }

    pub fn reset_pin(&mut self) {
        unsafe { hil_reset_pin(self.h) }
    }

    /// Worst-case cycles of an interrupt vector (vector to `reti`) and how
    /// often it ran.
    pub fn isr_max(&self, vec: u32) -> (u32, u64) {
        let mut n = 0;
        let c = unsafe { hil_isr_max(self.h, vec, &mut n) };
        (c, n)
    }

    /// Shortest and longest interval between M1's step edges within
    /// motions, the cycles from its first edge to its last, and its edges.
    pub fn step_intervals(&self) -> (u32, u32, u64, u64) {
        let (mut a, mut b, mut span, mut n) = (0, 0, 0, 0);
        unsafe { hil_step_intervals(self.h, &mut a, &mut b, &mut span, &mut n) };
        (a, b, span, n)
    }

    /// Instructions (and sleeps) simulated, and how many of them were sleeps.
    pub fn runs(&self) -> (u64, u64) {
        let (mut a, mut b) = (0, 0);
        unsafe { hil_runs(self.h, &mut a, &mut b) };
        (a, b)
    }

    /// The drivers' timing and the STOP latencies: shortest STEP high,
    /// STEP low, DIR set-up (cycles); STOPs measured, the longest latency
    /// (cycles, thousandths of a step period), the most ticks meanwhile.
    pub fn timing(&self) -> [u64; 7] {
        let mut t = [0u64; 7];
        unsafe { hil_timing(self.h, t.as_mut_ptr()) };
        t
    }

    /// The homing switch chain (ADC6): pressed or not.
    pub fn set_switch(&mut self, pressed: bool) {
        unsafe { hil_set_switch(self.h, pressed as u8) }
    }

    /// Put the motors at these counters (where the arm stands, unknown to
    /// the firmware).
    pub fn set_counters(&mut self, c: [i64; 6]) {
        unsafe { hil_set_counters(self.h, c.as_ptr()) }
    }

    /// The motors (bit i: motor i+1) whose STEP edges move nothing: stalled.
    pub fn freeze(&mut self, mask: u8) {
        unsafe { hil_freeze(self.h, mask) }
    }

    /// Frames lost to receive overruns (the USART's DOR0), since the start.
    pub fn overruns(&self) -> u64 {
        unsafe { hil_overruns(self.h) }
    }

    /// Whether the step timer runs (a motion is under way).
    pub fn stepping(&self) -> bool {
        unsafe { hil_stepping(self.h) != 0 }
    }

    pub fn resets(&self) -> u64 {
        unsafe { hil_resets(self.h) }
    }
}

impl Drop for Avr {
    fn drop(&mut self) {
        // SAFETY: `h` came from hil_new and is freed once.
        unsafe { hil_free(self.h) }
    }
}
