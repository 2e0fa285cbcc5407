//! The host's end of the board's UART: a pseudo-terminal of our own with a
//! symlink at `--link PATH` (simavr's uart_pty publishes under a fixed name
//! and signals its thread with SIGINT, so the harness does not use it).

use std::ffi::CStr;
use std::io;
use std::os::fd::RawFd;
use std::path::{Path, PathBuf};

pub struct Link {
    master: RawFd,
    // Held open so the pty survives hosts coming and going (no EIO on the
    // master between runs).
    slave: RawFd,
    path: PathBuf,
    target: String,
}

impl Link {
    pub fn create(path: &Path) -> io::Result<Link> {
        let (mut master, mut slave) = (-1, -1);
        let mut name = [0 as libc::c_char; 128];
        // SAFETY: out-pointers to locals; a name buffer larger than any pty path.
        let r = unsafe {
            libc::openpty(
                &mut master,
                &mut slave,
                name.as_mut_ptr(),
                std::ptr::null(),
                std::ptr::null(),
            )
        };
        if r != 0 {
            return Err(io::Error::last_os_error());
        }
        // SAFETY: openpty wrote a NUL-terminated name.
        let target = unsafe { CStr::from_ptr(name.as_ptr()) }
            .to_string_lossy()
            .into_owned();
        let link = Link {
            master,
            slave,
            path: path.to_path_buf(),
            target,
        };
        // Raw: without it the line discipline would echo the board's own
        // lines back to it before a host has set the port up.
        // SAFETY: a termios read, changed and written back on our own fds.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(slave, &mut t) == 0 {
                libc::cfmakeraw(&mut t);
                libc::tcsetattr(slave, libc::TCSANOW, &t);
            }
            let fl = libc::fcntl(master, libc::F_GETFL);
            libc::fcntl(master, libc::F_SETFL, fl | libc::O_NONBLOCK);
        }
        match std::fs::symlink_metadata(path) {
            Ok(m) if m.file_type().is_symlink() => std::fs::remove_file(path)?,
            Ok(_) => {
                return Err(io::Error::new(
                    io::ErrorKind::AlreadyExists,
                    format!("{} exists and is not a symlink", path.display()),
                ));
            }
            Err(_) => {}
        }
        std::os::unix::fs::symlink(&link.target, path)?;
        Ok(link)
    }

    pub fn device(&self) -> &str {
        &self.target
    }

    /// Bytes from the host, without waiting.
    pub fn read(&mut self) -> io::Result<Vec<u8>> {
        let mut buf = [0u8; 1024];
        // SAFETY: reading into a local buffer of the given size.
        let n = unsafe { libc::read(self.master, buf.as_mut_ptr().cast(), buf.len()) };
        if n < 0 {
            let e = io::Error::last_os_error();
            // EIO: no host has the port open right now.
            return match e.raw_os_error() {
                Some(libc::EAGAIN) | Some(libc::EIO) | Some(libc::EINTR) => Ok(Vec::new()),
                _ => Err(e),
            };
        }
        Ok(buf[..n as usize].to_vec())
    }

    /// Send bytes to the host; a host that reads nothing loses them, as it
    /// would on a real line (the board never waits for the host).
    pub fn write(&mut self, bytes: &[u8]) {
        let mut at = 0;
        while at < bytes.len() {
            // SAFETY: writing from a live slice.
            let n =
                unsafe { libc::write(self.master, bytes[at..].as_ptr().cast(), bytes.len() - at) };
            if n <= 0 {
                return;
            }
            at += n as usize;
        }
    }

    /// Wait up to `ms` for the host to send something.
    pub fn wait(&self, ms: i32) {
        let mut p = libc::pollfd {
            fd: self.master,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one pollfd on our own descriptor.
        unsafe {
            libc::poll(&mut p, 1, ms);
        }
    }

    /// Wait up to `d` for the host to send something (to the microsecond);
    /// whether it did.
    pub fn wait_for(&self, d: std::time::Duration) -> bool {
        let mut p = libc::pollfd {
            fd: self.master,
            events: libc::POLLIN,
            revents: 0,
        };
        let t = libc::timespec {
            tv_sec: d.as_secs() as libc::time_t,
            tv_nsec: d.subsec_nanos() as libc::c_long,
        };
        // SAFETY: one pollfd on our own descriptor, a timeout on the stack.
        let n = unsafe { libc::ppoll(&mut p, 1, &t, std::ptr::null()) };
        n > 0 && p.revents & libc::POLLIN != 0
    }

    /// A host killed without closing leaves the tty's exclusive flag set,
    /// and only root could open it again: clear it (as `arm board` does).
    pub fn clear_exclusive(&self) {
        // SAFETY: TIOCNXCL takes no argument.
        unsafe {
            libc::ioctl(self.slave, libc::TIOCNXCL);
        }
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        if std::fs::read_link(&self.path).is_ok_and(|t| t == Path::new(&self.target)) {
            let _ = std::fs::remove_file(&self.path);
        }
        // SAFETY: closing our own descriptors once.
        unsafe {
            libc::close(self.master);
            libc::close(self.slave);
        }
    }
}
