//! The wire: JSON-RPC messages framed by `Content-Length` headers. Reading
//! is our own, and forgiving, because `lsp_server::Message::read` ends the
//! stream on the first body that is not a message: here a body that is
//! not UTF-8 or not JSON is answered with a parse error (id `null`, as
//! JSON-RPC says), one that is JSON but not a message with an invalid
//! request, and the next frame is read. Only the end of the input (or a
//! header that cannot be framed at all, skipped to the next blank line)
//! stops a frame. Writing is `lsp_server::Message::write`.

use lsp_server::{ErrorCode, Message};
use serde_json::Value;
use std::io::{self, BufRead, Read, Write};

/// The largest body read (a document of the largest script is far less).
pub const MAX_BODY: usize = 64 << 20;
/// The longest header line kept.
const MAX_HEADER_LINE: usize = 8 << 10;

/// One frame of the input.
#[derive(Debug)]
pub enum Frame {
    Message(Message),
    /// A body that is not a message: answer with this error.
    Bad {
        id: Value,
        code: ErrorCode,
        message: String,
    },
}

fn bad(id: Value, code: ErrorCode, message: impl Into<String>) -> Frame {
    Frame::Bad {
        id,
        code,
        message: message.into(),
    }
}

/// Read one header line (without its line break); `None` at the end.
fn header_line(r: &mut impl BufRead) -> io::Result<Option<Vec<u8>>> {
    let mut line = vec![];
    let n = r
        .by_ref()
        .take(MAX_HEADER_LINE as u64)
        .read_until(b'\n', &mut line)?;
    if n == 0 {
        return Ok(None);
    }
    if line.last() != Some(&b'\n') && n == MAX_HEADER_LINE {
        // Too long: drop the rest of it.
        let mut rest = vec![];
        r.read_until(b'\n', &mut rest)?;
    }
    while matches!(line.last(), Some(b'\n' | b'\r')) {
        line.pop();
    }
    Ok(Some(line))
}

/// Read the next frame; `None` at the end of the input.
pub fn read(r: &mut impl BufRead) -> io::Result<Option<Frame>> {
    let mut length: Option<usize> = None;
    let mut bad_header = None;
    let mut any = false;
    loop {
        let Some(line) = header_line(r)? else {
            return Ok(None);
        };
        if line.is_empty() {
            if any {
                break;
            }
            continue; // blank lines between frames
        }
        any = true;
        let text = String::from_utf8_lossy(&line);
        let Some((name, value)) = text.split_once(':') else {
            bad_header = Some(format!("a header line without `:`: {:?}", text));
            continue;
        };
        if name.trim().eq_ignore_ascii_case("content-length") {
            match value.trim().parse::<usize>() {
                Ok(n) => length = Some(n),
                Err(_) => bad_header = Some(format!("Content-Length `{}`", value.trim())),
            }
        }
    }
    let Some(n) = length else {
        return Ok(Some(bad(
            Value::Null,
            ErrorCode::ParseError,
            bad_header.unwrap_or_else(|| "a frame without Content-Length".into()),
        )));
    };
    if n > MAX_BODY {
        io::copy(&mut r.by_ref().take(n as u64), &mut io::sink())?;
        return Ok(Some(bad(
            Value::Null,
            ErrorCode::ParseError,
            format!("a body of {n} bytes; the most is {MAX_BODY}"),
        )));
    }
    let mut body = vec![0; n];
    if let Err(e) = r.read_exact(&mut body) {
        return match e.kind() {
            io::ErrorKind::UnexpectedEof => Ok(None),
            _ => Err(e),
        };
    }
    Ok(Some(parse(&body)))
}

/// A body as a message.
pub fn parse(body: &[u8]) -> Frame {
    let Ok(text) = std::str::from_utf8(body) else {
        return bad(Value::Null, ErrorCode::ParseError, "the body is not UTF-8");
    };
    let value: Value = match serde_json::from_str(text) {
        Ok(v) => v,
        Err(e) => return bad(Value::Null, ErrorCode::ParseError, format!("not JSON: {e}")),
    };
    let id = value.get("id").cloned().unwrap_or(Value::Null);
    // A JSON-RPC id is a number or a string; lsp-server takes 32-bit ones.
    let id_ok =
        matches!(&id, Value::String(_)) || id.as_i64().is_some_and(|n| i32::try_from(n).is_ok());
    if !value.is_object() || (value.get("id").is_some() && !id_ok) {
        let id = if id_ok { id } else { Value::Null };
        return bad(id, ErrorCode::InvalidRequest, "not a JSON-RPC message");
    }
    match serde_json::from_value::<Message>(value) {
        Ok(m) => Frame::Message(m),
        Err(e) => bad(
            id,
            ErrorCode::InvalidRequest,
            format!("not a JSON-RPC message: {e}"),
        ),
    }
}

/// Write a message.
pub fn write(w: &mut impl Write, m: &Message) -> io::Result<()> {
    m.write(w)
}

/// Write an error answer with an id that lsp-server cannot hold (`null`).
pub fn write_error(
    w: &mut impl Write,
    id: &Value,
    code: ErrorCode,
    message: &str,
) -> io::Result<()> {
    let body = serde_json::json!({
        "jsonrpc": "2.0",
        "id": id,
        "error": { "code": code as i32, "message": message },
    })
    .to_string();
    write!(w, "Content-Length: {}\r\n\r\n{body}", body.len())?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(input: &[u8]) -> Vec<Frame> {
        let mut r = io::BufReader::new(input);
        let mut out = vec![];
        while let Some(f) = read(&mut r).unwrap() {
            out.push(f);
        }
        out
    }

    fn framed(body: &[u8]) -> Vec<u8> {
        let mut v = format!("Content-Length: {}\r\n\r\n", body.len()).into_bytes();
        v.extend_from_slice(body);
        v
    }

    #[test]
    fn bad_bodies_are_answered_and_the_stream_goes_on() {
        let mut input = vec![];
        input.extend(framed(br#"{"jsonrpc":"2.0","id":1,"method":"shutdown"}"#));
        input.extend(framed(b"{not json"));
        input.extend(framed(&[0xff, 0xfe, b'{', b'}']));
        input.extend(framed(br#"[1,2]"#));
        input.extend(framed(br#"{"jsonrpc":"2.0","id":7,"params":3}"#));
        input.extend(b"Content-Length: zz\r\n\r\n");
        input.extend(framed(br#"{"jsonrpc":"2.0","method":"exit"}"#));
        let f = frames(&input);
        assert_eq!(f.len(), 7, "{f:?}");
        assert!(matches!(&f[0], Frame::Message(Message::Request(r)) if r.method == "shutdown"));
        assert!(matches!(
            &f[1],
            Frame::Bad {
                code: ErrorCode::ParseError,
                ..
            }
        ));
        assert!(matches!(
            &f[2],
            Frame::Bad {
                code: ErrorCode::ParseError,
                ..
            }
        ));
        assert!(matches!(
            &f[3],
            Frame::Bad {
                code: ErrorCode::InvalidRequest,
                ..
            }
        ));
        assert!(matches!(&f[4], Frame::Bad { code: ErrorCode::InvalidRequest, id, .. } if id == 7));
        assert!(matches!(
            &f[5],
            Frame::Bad {
                code: ErrorCode::ParseError,
                ..
            }
        ));
        assert!(matches!(&f[6], Frame::Message(Message::Notification(n)) if n.method == "exit"));
    }

    #[test]
    fn a_cut_frame_is_the_end() {
        let mut input = framed(br#"{"jsonrpc":"2.0","method":"exit"}"#);
        input.truncate(input.len() - 3);
        assert!(frames(&input).is_empty());
        assert!(frames(b"").is_empty());
    }
}
