//! Seeded edits of valid inputs: text edits for TOML files (numbers and words swapped for
//! hostile ones, lines dropped, doubled or cut), byte edits for binary files (bits flipped,
//! bytes and little-endian words overwritten, the file cut short).

use proptest::prelude::*;

/// Numbers that break sizes, ranges and integer parsing.
const NUMBERS: &[&str] = &[
    "0",
    "-1",
    "-0.0",
    "0.5",
    "1.5",
    "2",
    "3",
    "1e-300",
    "1e12",
    "1e308",
    "-1e308",
    "nan",
    "inf",
    "-inf",
    "4294967297",
    "9223372036854775807",
    "18446744073709551615",
    "\"7\"",
    "[]",
    "{}",
];

/// Words that name nothing, or the wrong kind of thing, or a missing file.
const WORDS: &[&str] = &[
    "",
    "box",
    "extruded",
    "mesh",
    "sphere",
    "ula",
    "upa",
    "single",
    "thermal",
    "snr",
    "none",
    "concrete",
    "moon_dust",
    "meshes/missing.ply",
    "meshes/depot.ply",
    "scene.xml",
    "skysense",
    "classical",
    "ddpm",
    "mean",
    "sincos",
    "VGH9",
    "../",
    "\u{0}",
    "\u{10FFFF}",
];

/// One edit of a text; indices are taken modulo what the text holds when it is applied.
#[derive(Debug, Clone)]
pub enum TextEdit {
    /// Replace the i-th number literal.
    Number(usize, &'static str),
    /// Replace the i-th quoted string's contents.
    Word(usize, &'static str),
    /// Drop the i-th line.
    DeleteLine(usize),
    /// Write the i-th line twice.
    DuplicateLine(usize),
    /// Insert the text at a byte position.
    Insert(usize, String),
    /// Cut the text at a byte position.
    Truncate(usize),
}

/// A list of 1 to 6 text edits.
pub fn text_edits() -> impl Strategy<Value = Vec<TextEdit>> {
    let edit = prop_oneof![
        4 => (any::<usize>(), proptest::sample::select(NUMBERS)).prop_map(|(i, v)| TextEdit::Number(i, v)),
        2 => (any::<usize>(), proptest::sample::select(WORDS)).prop_map(|(i, v)| TextEdit::Word(i, v)),
        1 => any::<usize>().prop_map(TextEdit::DeleteLine),
        1 => any::<usize>().prop_map(TextEdit::DuplicateLine),
        1 => (any::<usize>(), proptest::collection::vec(prop_oneof![Just(b'\n'), Just(b'['), Just(b'"'), 32u8..127], 1..12))
            .prop_map(|(at, bytes)| TextEdit::Insert(at, String::from_utf8(bytes).expect("ASCII"))),
        1 => any::<usize>().prop_map(TextEdit::Truncate),
    ];
    proptest::collection::vec(edit, 1..6)
}

/// Byte ranges of number literals (a digit, or a sign or dot before one, not inside a word).
fn numbers(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit()
            || (matches!(b[i], b'-' | b'+' | b'.') && b.get(i + 1).is_some_and(u8::is_ascii_digit));
        let after_word = i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_');
        if starts && !after_word {
            let start = i;
            i += 1;
            while i < b.len() && (b[i].is_ascii_digit() || matches!(b[i], b'.' | b'e' | b'E' | b'+' | b'-' | b'_')) {
                i += 1;
            }
            out.push((start, i));
        } else {
            i += 1;
        }
    }
    out
}

/// Byte ranges of the contents of one-line double-quoted strings.
fn words(text: &str) -> Vec<(usize, usize)> {
    let quotes: Vec<usize> = text.match_indices('"').map(|(i, _)| i).collect();
    quotes.chunks_exact(2).filter(|q| !text[q[0]..q[1]].contains('\n')).map(|q| (q[0] + 1, q[1])).collect()
}

/// The largest char boundary of `text` at or below `at`.
fn boundary(text: &str, at: usize) -> usize {
    (0..=at.min(text.len())).rev().find(|&i| text.is_char_boundary(i)).unwrap_or(0)
}

/// Applies `edits` in order to `text`.
pub fn apply_text(text: &str, edits: &[TextEdit]) -> String {
    let mut text = text.to_string();
    for edit in edits {
        let replace = |text: &mut String, ranges: Vec<(usize, usize)>, i: usize, value: &str| {
            if !ranges.is_empty() {
                let (a, b) = ranges[i % ranges.len()];
                text.replace_range(a..b, value);
            }
        };
        match edit {
            TextEdit::Number(i, v) => {
                let ranges = numbers(&text);
                replace(&mut text, ranges, *i, v)
            }
            TextEdit::Word(i, v) => {
                let ranges = words(&text);
                replace(&mut text, ranges, *i, v)
            }
            TextEdit::DeleteLine(i) | TextEdit::DuplicateLine(i) => {
                let mut lines: Vec<&str> = text.lines().collect();
                if !lines.is_empty() {
                    let i = i % lines.len();
                    if matches!(edit, TextEdit::DeleteLine(_)) {
                        lines.remove(i);
                    } else {
                        lines.insert(i, lines[i]);
                    }
                }
                text = lines.join("\n");
            }
            TextEdit::Insert(at, s) => {
                let at = boundary(&text, at % (text.len() + 1));
                text.insert_str(at, s);
            }
            TextEdit::Truncate(at) => text.truncate(boundary(&text, at % (text.len() + 1))),
        }
    }
    text
}

/// Little-endian words that break sizes and offsets when written over a length or address.
const WORDS64: &[u64] = &[0, 1, 0xff, 0x7fff_ffff, 0xffff_ffff, 1 << 32, 1 << 40, 1 << 62, u64::MAX];

/// Widths, in bytes, of the words written over a file.
const WIDTHS: &[usize] = &[1, 2, 4, 8];

/// One edit of a binary file; offsets are taken modulo the file's length when applied.
#[derive(Debug, Clone)]
pub enum ByteEdit {
    /// Flip one bit.
    Flip(usize, u8),
    /// Overwrite one byte.
    Set(usize, u8),
    /// Overwrite 1, 2, 4 or 8 bytes with the low bytes of a little-endian word.
    Word(usize, u64, usize),
    /// Cut the file at an offset.
    Truncate(usize),
}

/// A list of 1 to 8 byte edits, offsets biased to the first `head` bytes (HDF5's superblock,
/// object headers and B-trees sit there in small files).
pub fn byte_edits(head: usize) -> impl Strategy<Value = Vec<ByteEdit>> {
    let offset = prop_oneof![3 => 0..head, 1 => any::<usize>()];
    let edit = prop_oneof![
        3 => (offset.clone(), 0u8..8).prop_map(|(at, bit)| ByteEdit::Flip(at, bit)),
        3 => (offset.clone(), any::<u8>()).prop_map(|(at, v)| ByteEdit::Set(at, v)),
        3 => (offset.clone(), proptest::sample::select(WORDS64), proptest::sample::select(WIDTHS))
            .prop_map(|(at, v, n)| ByteEdit::Word(at, v, n)),
        1 => offset.prop_map(ByteEdit::Truncate),
    ];
    proptest::collection::vec(edit, 1..8)
}

/// Applies `edits` in order to `bytes`.
pub fn apply_bytes(bytes: &[u8], edits: &[ByteEdit]) -> Vec<u8> {
    let mut out = bytes.to_vec();
    for edit in edits {
        if out.is_empty() {
            break;
        }
        let len = out.len();
        match *edit {
            ByteEdit::Flip(at, bit) => out[at % len] ^= 1 << bit,
            ByteEdit::Set(at, v) => out[at % len] = v,
            ByteEdit::Word(at, v, n) => {
                let at = at % len;
                let n = n.min(len - at);
                out[at..at + n].copy_from_slice(&v.to_le_bytes()[..n]);
            }
            ByteEdit::Truncate(at) => out.truncate(at % len),
        }
    }
    out
}

#[test]
fn edits_land_where_they_say() {
    let text = "a = 1.5\nb = \"box\"\nc = [-2, 3e4]";
    assert_eq!(numbers(text).len(), 3);
    assert_eq!(apply_text(text, &[TextEdit::Number(2, "nan")]), "a = 1.5\nb = \"box\"\nc = [-2, nan]");
    assert_eq!(apply_text(text, &[TextEdit::Word(0, "mesh")]), "a = 1.5\nb = \"mesh\"\nc = [-2, 3e4]");
    assert_eq!(apply_text(text, &[TextEdit::DeleteLine(4)]), "a = 1.5\nc = [-2, 3e4]");
    assert_eq!(apply_bytes(&[0, 0, 0], &[ByteEdit::Word(1, u64::MAX, 8)]), [0, 255, 255]);
    assert_eq!(apply_bytes(&[1, 2, 3], &[ByteEdit::Flip(3, 1), ByteEdit::Truncate(2)]), [3, 2]);
}
