//! Standard output, every write checked: a closed pipe (the reader went
//! away, as with `arm run … | head -2`) ends the program quietly
//! ([`Phase::Closed`], as `cat` ends), any other failure (a full disk,
//! `/dev/full`) is A020, exit 74. Every command writes its standard output
//! through here, so no write failure is ignored or panics.

use super::{Code, Error, Phase};
use std::io::{self, Write};

/// The error for a failed write of `what` ("the trace", "the plot", …).
pub fn error(e: &io::Error, what: &str) -> Error {
    if e.kind() == io::ErrorKind::BrokenPipe {
        Error::new(
            Phase::Closed,
            Code::Io,
            format!("standard output closed while writing {what}"),
        )
    } else {
        Error::new(
            Phase::Io,
            Code::Io,
            format!("cannot write {what} to standard output: {e}"),
        )
        .help("standard output could not be written (a full disk or device?)")
    }
}

/// Write `text` (all of it) to standard output and flush it.
pub fn print(text: &str, what: &str) -> Result<(), Error> {
    let mut o = io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .map_err(|e| error(&e, what))
}

/// Whether an error is the quiet end of a closed standard output.
pub fn is_closed(e: &Error) -> bool {
    e.phase == Phase::Closed
}
