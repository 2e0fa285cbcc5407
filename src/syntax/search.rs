//! Byte search for the reader and the nesting scan, without run-time CPU detection.
//!
//! `memchr::memchr` picks AVX2 or SSE2 at its first call through std's feature
//! detection, which runs CPUID several times; under a hypervisor each CPUID
//! leaves the guest, and in a short `arm run` that first call was about 5 % of
//! the process (issue 26). SSE2 is part of x86_64 itself, so memchr's SSE2
//! searchers need no detection; other targets use memchr's portable ones.

#[cfg(target_arch = "x86_64")]
use memchr::arch::x86_64::sse2::memchr::{One, Three, Two};

#[cfg(not(target_arch = "x86_64"))]
use memchr::arch::all::memchr::{One, Three, Two};

/// The first `a` in `hay`.
#[inline]
pub(crate) fn find1(a: u8, hay: &[u8]) -> Option<usize> {
    one(a).find(hay)
}

/// The first `a` or `b` in `hay`.
#[inline]
pub(crate) fn find2(a: u8, b: u8, hay: &[u8]) -> Option<usize> {
    two(a, b).find(hay)
}

/// The first `a`, `b` or `c` in `hay`.
#[inline]
pub(crate) fn find3(a: u8, b: u8, c: u8, hay: &[u8]) -> Option<usize> {
    three(a, b, c).find(hay)
}

#[cfg(target_arch = "x86_64")]
fn one(a: u8) -> One {
    // SAFETY: SSE2 is in every x86_64 CPU (the target's baseline features).
    unsafe { One::new_unchecked(a) }
}
#[cfg(target_arch = "x86_64")]
fn two(a: u8, b: u8) -> Two {
    // SAFETY: as in `one`.
    unsafe { Two::new_unchecked(a, b) }
}
#[cfg(target_arch = "x86_64")]
fn three(a: u8, b: u8, c: u8) -> Three {
    // SAFETY: as in `one`.
    unsafe { Three::new_unchecked(a, b, c) }
}

#[cfg(not(target_arch = "x86_64"))]
fn one(a: u8) -> One {
    One::new(a)
}
#[cfg(not(target_arch = "x86_64"))]
fn two(a: u8, b: u8) -> Two {
    Two::new(a, b)
}
#[cfg(not(target_arch = "x86_64"))]
fn three(a: u8, b: u8, c: u8) -> Three {
    Three::new(a, b, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every position and every needle against a plain scan, across the
    /// 16-byte blocks the SSE2 searchers read.
    #[test]
    fn finds_what_a_plain_scan_finds() {
        let hay: Vec<u8> = (0..200u32).map(|i| (i * 37 % 251) as u8).collect();
        for start in 0..40 {
            let h = &hay[start..];
            for n in [0u8, 10, 35, 77, 200, 250, 255] {
                let plain = |set: &[u8]| h.iter().position(|b| set.contains(b));
                assert_eq!(find1(n, h), plain(&[n]));
                assert_eq!(find2(n, 13, h), plain(&[n, 13]));
                assert_eq!(find3(n, 13, 99, h), plain(&[n, 13, 99]));
            }
        }
    }
}
