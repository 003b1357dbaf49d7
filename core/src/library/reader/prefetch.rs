//! The streaming reader's fast path: each maneuver of the `maneuvers` array
//! cut out of the input and parsed from a slice, ahead of the streaming
//! parser, which then reads a placeholder in its place.
//!
//! Why: serde_json over an `io::Read` goes byte by byte and keeps a line and
//! column for every byte, several times slower than parsing from a slice;
//! a library file is almost all maneuvers.
//!
//! Exactness: the streaming parser still reads every byte outside the
//! maneuvers, so the file's structure is checked and reported as before. A
//! placeholder stands for a maneuver that parsed whole (`0`, then the
//! maneuver's line breaks and as many spaces as its last line had bytes), so
//! every position after it is the one the file has. Anything the fast path
//! does not take — a maneuver that fails to parse, a file whose head it does
//! not follow — goes through untouched from there on, and the streaming
//! parser finds what it always found. A placeholder is only ever read after
//! every byte before it was accepted by the streaming parser, so the head's
//! own scan need not judge malformed input.

use super::lenient;
use super::scanner::{self, Scan};
use crate::library::LearnedManeuver;
use std::cell::RefCell;
use std::collections::VecDeque;
use std::io::{self, Read};
use std::rc::Rc;

/// The maneuvers the fast path parsed, in order: the first elements of the
/// `maneuvers` array, each standing in the text as a placeholder. The
/// elements after them are in the text as they are.
pub(super) type Prefetched = Rc<RefCell<VecDeque<LearnedManeuver>>>;

/// Input read at a time.
const READ_BYTES: usize = 256 * 1024;
/// A maneuver longer than this goes to the streaming parser (memory bound).
const MAX_ELEMENT_BYTES: usize = 8 * 1024 * 1024;

/// Where the fast path is in the file.
enum Phase {
    /// Before the `maneuvers` array: following the head for its start.
    Head(Head),
    /// Inside the array: before an element (just after `[` or `,`).
    Element { first: bool },
    /// Inside the array: after an element.
    AfterElement,
    /// Everything from here on goes through as it is.
    Through,
}

/// The scan of the file's head, enough to find the top-level object's
/// `maneuvers` key and the `[` of its value.
#[derive(Default)]
struct Head {
    started: bool,
    depth: usize,
    in_string: bool,
    escaped: bool,
    /// At depth 1: what the next token is.
    expect: Expect,
    /// The key being read at depth 1 (while `in_key`).
    key: Vec<u8>,
    in_key: bool,
    /// The last key at depth 1 was `maneuvers`, written without escapes.
    maneuvers_key: bool,
}

#[derive(Default, PartialEq)]
enum Expect {
    #[default]
    Key,
    Colon,
    Value,
    /// A value is under way or done; a comma comes next.
    Comma,
}

/// What the head's scan made of one byte.
enum Step {
    Continue,
    /// The byte is the `[` of the `maneuvers` array.
    ArrayStart,
    /// The fast path cannot follow this file: everything goes through.
    GiveUp,
}

impl Head {
    fn step(&mut self, b: u8) -> Step {
        if self.in_string {
            if self.escaped {
                self.escaped = false;
            } else if b == b'\\' {
                self.escaped = true;
                if self.in_key {
                    // An escaped key may decode to `maneuvers`: not followed.
                    return Step::GiveUp;
                }
            } else if b == b'"' {
                self.in_string = false;
                if self.in_key {
                    self.in_key = false;
                    self.maneuvers_key = self.key == b"maneuvers";
                    self.expect = Expect::Colon;
                }
            } else if self.in_key && self.key.len() <= 16 {
                self.key.push(b);
            }
            return Step::Continue;
        }
        if matches!(b, b' ' | b'\n' | b'\t' | b'\r') {
            return Step::Continue;
        }
        if !self.started {
            self.started = true;
            if b != b'{' {
                return Step::GiveUp;
            }
            self.depth = 1;
            return Step::Continue;
        }
        if self.depth > 1 {
            match b {
                b'"' => self.in_string = true,
                b'{' | b'[' => self.depth += 1,
                b'}' | b']' => self.depth -= 1,
                _ => {}
            }
            return Step::Continue;
        }
        // Depth 1: the top-level object's keys and values.
        match (b, &self.expect) {
            (b'"', Expect::Key) => {
                self.in_string = true;
                self.in_key = true;
                self.key.clear();
            }
            (b':', Expect::Colon) => self.expect = Expect::Value,
            (b',', _) => self.expect = Expect::Key,
            (b'[', Expect::Value) if self.maneuvers_key => return Step::ArrayStart,
            (_, Expect::Value) if self.maneuvers_key => return Step::GiveUp,
            (b'}' | b']', _) => return Step::GiveUp,
            (b'{' | b'[', _) => {
                self.depth += 1;
                self.expect = Expect::Comma;
            }
            (b'"', _) => {
                self.in_string = true;
                self.expect = Expect::Comma;
            }
            _ => self.expect = Expect::Comma,
        }
        Step::Continue
    }
}

/// The input as the streaming parser reads it: maneuvers it parsed replaced
/// by placeholders, their values in `prefetched`.
pub(super) struct Prefetch<R> {
    input: R,
    lenient: bool,
    prefetched: Prefetched,
    /// Input read and not yet handled: `buf[start..]`.
    buf: Vec<u8>,
    start: usize,
    /// Text ready for the parser: `out[out_at..]`.
    out: Vec<u8>,
    out_at: usize,
    phase: Phase,
    /// The input's end was read.
    ended: bool,
    /// An input error, handed on once everything read before it was.
    failed: Option<io::Error>,
}

impl<R: Read> Prefetch<R> {
    pub fn new(input: R, lenient: bool, prefetched: Prefetched) -> Self {
        Self {
            input,
            lenient,
            prefetched,
            buf: Vec::new(),
            start: 0,
            out: Vec::new(),
            out_at: 0,
            phase: Phase::Head(Head::default()),
            ended: false,
            failed: None,
        }
    }

    /// Reads more input after what is unhandled; false at its end or on an
    /// error (kept for later).
    fn fill(&mut self) -> bool {
        if self.ended || self.failed.is_some() {
            return false;
        }
        self.buf.drain(..self.start);
        self.start = 0;
        let len = self.buf.len();
        self.buf.resize(len + READ_BYTES, 0);
        let got = loop {
            match self.input.read(&mut self.buf[len..]) {
                Ok(n) => break Ok(n),
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => break Err(e),
            }
        };
        match got {
            Ok(0) => {
                self.buf.truncate(len);
                self.ended = true;
                false
            }
            Ok(n) => {
                self.buf.truncate(len + n);
                true
            }
            Err(e) => {
                self.buf.truncate(len);
                self.failed = Some(e);
                false
            }
        }
    }

    /// Handles input until some text is ready or nothing more can be.
    fn produce(&mut self) {
        self.out.clear();
        self.out_at = 0;
        loop {
            if let Phase::Through = self.phase {
                // The unhandled input goes out as it is.
                self.out.extend_from_slice(&self.buf[self.start..]);
                self.start = self.buf.len();
                if !self.out.is_empty() || !self.fill() {
                    return;
                }
                continue;
            }
            if self.start == self.buf.len() {
                if !self.out.is_empty() || !self.fill() {
                    if self.out.is_empty() {
                        self.phase = Phase::Through;
                    }
                    return;
                }
                continue;
            }
            if !self.advance() {
                // An element needs more input than is here: what is ready
                // goes first, so the parse never runs further ahead than
                // one read of input (the maneuvers it holds are bounded).
                if !self.out.is_empty() {
                    return;
                }
                if !self.fill() {
                    self.phase = Phase::Through;
                }
            }
        }
    }

    /// One step of the scan at `buf[start]`; false when an element is cut
    /// off by the end of what was read.
    fn advance(&mut self) -> bool {
        let b = self.buf[self.start];
        match &mut self.phase {
            Phase::Head(head) => match head.step(b) {
                Step::Continue => self.pass(1),
                Step::ArrayStart => {
                    self.pass(1);
                    self.phase = Phase::Element { first: true };
                }
                Step::GiveUp => self.phase = Phase::Through,
            },
            _ if matches!(b, b' ' | b'\n' | b'\t' | b'\r') => self.pass(1),
            Phase::Element { .. } if b == b'{' => return self.element(),
            Phase::Element { first: true } if b == b']' => {
                self.pass(1);
                self.phase = Phase::Through;
            }
            Phase::AfterElement if b == b',' => {
                self.pass(1);
                self.phase = Phase::Element { first: false };
            }
            Phase::AfterElement if b == b']' => {
                self.pass(1);
                self.phase = Phase::Through;
            }
            _ => self.phase = Phase::Through,
        }
        true
    }

    fn pass(&mut self, n: usize) {
        self.out.extend_from_slice(&self.buf[self.start..self.start + n]);
        self.start += n;
    }

    /// The element starting at `buf[start]` (a `{`): parsed and replaced by
    /// a placeholder, or handed on as it is; false if it runs past what was read.
    fn element(&mut self) -> bool {
        let text = &self.buf[self.start..];
        match scanner::maneuver(text) {
            Scan::Scanned(s) => {
                put_placeholder(s.line_breaks, s.last_line_bytes, &mut self.out);
                self.start += s.len;
                self.prefetched.borrow_mut().push_back(s.maneuver);
                self.phase = Phase::AfterElement;
                return true;
            }
            Scan::Cut if !self.ended && self.failed.is_none() && text.len() <= MAX_ELEMENT_BYTES => return false,
            // Cut off by the input's end, or not of the scanner's subset: serde_json's.
            Scan::Cut | Scan::Declined => {}
        }
        let parsed = if self.lenient {
            parse_one::<lenient::Maneuver>(text).map(|(m, len)| (m.into(), len))
        } else {
            parse_one::<LearnedManeuver>(text)
        };
        let (m, len) = match parsed {
            Ok(done) => done,
            Err(e) if e.is_eof() && !self.ended && self.failed.is_none() && text.len() <= MAX_ELEMENT_BYTES => {
                return false;
            }
            // Not taken (malformed, invalid, too long, or cut off by the
            // input's end): from here on the streaming parser reads the text.
            Err(_) => {
                self.phase = Phase::Through;
                return true;
            }
        };
        // Parsed from its own slice, a maneuver sits two levels above where
        // it is in the file; that cannot change the outcome: its fields'
        // nesting is fixed by their types, and serde_json skips unknown
        // fields without a depth limit.
        placeholder(&text[..len], &mut self.out);
        self.start += len;
        self.prefetched.borrow_mut().push_back(m);
        self.phase = Phase::AfterElement;
        true
    }
}

/// The first value of `text` as a `T`, and how many bytes it took.
fn parse_one<T: serde::de::DeserializeOwned>(text: &[u8]) -> serde_json::Result<(T, usize)> {
    let mut stream = serde_json::Deserializer::from_slice(text).into_iter::<T>();
    match stream.next() {
        Some(Ok(value)) => Ok((value, stream.byte_offset())),
        Some(Err(e)) => Err(e),
        None => Err(serde::de::Error::custom("no value")),
    }
}

/// `0`, then `element`'s line breaks, then as many spaces as its last line
/// has bytes after the `0`'s: the same length on its last line, so the
/// text after it keeps its line and column.
fn placeholder(element: &[u8], out: &mut Vec<u8>) {
    let breaks = element.iter().filter(|&&c| c == b'\n').count();
    let last_line = match element.iter().rposition(|&c| c == b'\n') {
        Some(at) => element.len() - at - 1,
        None => element.len(),
    };
    put_placeholder(breaks, last_line, out);
}

/// The placeholder of an element with `breaks` line breaks and
/// `last_line_bytes` bytes after the last (all of it without one).
fn put_placeholder(breaks: usize, last_line_bytes: usize, out: &mut Vec<u8>) {
    out.push(b'0');
    out.resize(out.len() + breaks, b'\n');
    // Without a break the `0` itself stands for the element's first byte.
    let spaces = if breaks == 0 {
        last_line_bytes - 1
    } else {
        last_line_bytes
    };
    out.resize(out.len() + spaces, b' ');
}

impl<R: Read> Read for Prefetch<R> {
    fn read(&mut self, into: &mut [u8]) -> io::Result<usize> {
        if self.out_at == self.out.len() {
            self.produce();
            if self.out.is_empty() {
                return match self.failed.take() {
                    Some(e) => Err(e),
                    None => Ok(0),
                };
            }
        }
        let n = into.len().min(self.out.len() - self.out_at);
        into[..n].copy_from_slice(&self.out[self.out_at..self.out_at + n]);
        self.out_at += n;
        Ok(n)
    }
}
