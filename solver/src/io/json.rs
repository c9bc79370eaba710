//! Reading the JSON files a user writes (decks, scenario files, arm data): every
//! error names the value that failed by its path in the document (`gains.kp`,
//! `elements[3].nodes[1]`), as `serde_path_to_error` tracks it while serde_json
//! parses, plus serde_json's line and column.
//!
//! The file is read as bytes and parsed with `serde_json::from_slice`, so bytes
//! that are not UTF-8 are a parse error with a position like any other, not an
//! I/O error. serde_json stops at 128 levels of nesting (its recursion limit), so
//! a deeply nested array is an error, not a stack overflow; serde caps what a
//! sequence preallocates from its size hint, so no length in the text reserves
//! memory before the elements are there.

use std::fmt;
use std::path::Path;

use serde::de::DeserializeOwned;

/// Files larger than this are refused before they are read [bytes]: 256 MiB. The
/// largest file the project reads is a deck of the deformable arm, a few MB; a
/// file this size is a mistake (a wrong path), and reading it whole would take
/// that much memory and more for its parse.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// A JSON document that does not parse into the expected type.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct JsonError {
    /// The path of the value being read when it failed, e.g. `gains.kp` or
    /// `elements[3].nodes[1]`; empty at the top level (a syntax error before any
    /// field, a missing top-level field: serde_json's message names it).
    pub path: String,
    pub line: usize,
    pub column: usize,
    /// serde_json's message (it ends with "at line L column C").
    pub message: String,
}

impl fmt::Display for JsonError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.path.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "{}: {}", self.path, self.message)
        }
    }
}

impl std::error::Error for JsonError {}

/// Parses `bytes` as a `T`, the error naming the path of the failing value.
pub fn from_slice<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, JsonError> {
    let error = |path: String, e: serde_json::Error| JsonError {
        // The crate writes the top level as ".".
        path: if path == "." {
            String::new()
        } else {
            one_line(&path)
        },
        line: e.line(),
        column: e.column(),
        message: one_line(&e.to_string()),
    };
    let mut de = serde_json::Deserializer::from_slice(bytes);
    let value: T = serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        error(path, e.into_inner())
    })?;
    // Trailing characters after the document are an error too (as in
    // serde_json::from_slice), at the top level.
    de.end().map_err(|e| error(String::new(), e))?;
    Ok(value)
}

/// `s` with its control characters escaped (`\n`, `\u{1}`): a key in the file may
/// hold a line break (written `\n` in the JSON), and an error is one line.
fn one_line(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// Reads a file's bytes, refusing one over [`MAX_FILE_BYTES`] before reading it.
/// The error is the reason alone (the caller names the file).
pub fn read_bytes(path: &Path) -> Result<Vec<u8>, String> {
    let len = std::fs::metadata(path).map_err(|e| e.to_string())?.len();
    if len > MAX_FILE_BYTES {
        return Err(format!(
            "{len} bytes is more than the {MAX_FILE_BYTES} bytes a JSON input may have"
        ));
    }
    std::fs::read(path).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        #[allow(dead_code)]
        kp: f64,
    }
    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Outer {
        #[allow(dead_code)]
        gains: Vec<Inner>,
    }

    #[test]
    fn the_error_names_the_path_of_the_failing_value() {
        let e = from_slice::<Outer>(br#"{"gains": [{"kp": 1}, {"kp": "x"}]}"#).unwrap_err();
        assert_eq!(e.path, "gains[1].kp");
        assert!(e.message.starts_with("invalid type: string \"x\""), "{e}");
        // Column 32 is the closing quote of "x" (serde_json reports where it stopped).
        assert_eq!((e.line, e.column), (1, 32), "{e}");
    }

    #[test]
    fn top_level_errors_have_no_path_and_trailing_text_is_refused() {
        let e = from_slice::<Outer>(b"{}").unwrap_err();
        assert_eq!(e.to_string(), "missing field `gains` at line 1 column 2");
        let e = from_slice::<Outer>(br#"{"gains": []} x"#).unwrap_err();
        assert!(e.message.starts_with("trailing characters"), "{e}");
        assert_eq!(e.path, "");
    }

    #[test]
    fn a_line_break_in_a_key_is_escaped_in_the_one_line_message() {
        // The JSON text `"g\nains"` is a key with a line break in it.
        let e = from_slice::<Outer>(br#"{"g\nains": []}"#).unwrap_err();
        assert!(e.message.starts_with("unknown field `g\\nains`"), "{e}");
        assert!(!e.to_string().contains('\n'));
    }

    #[test]
    fn bytes_that_are_not_utf8_and_deep_nesting_are_parse_errors() {
        let e = from_slice::<Outer>(b"{\"gains\": [{\"kp\": \xff}]}").unwrap_err();
        assert_eq!(e.path, "gains[0].kp", "{e}");
        // A typed field refuses the first bracket too many; a free-form value stops
        // at serde_json's 128 levels instead of recursing 100 000 deep.
        let nest = format!("{}{}", "[".repeat(100_000), "]".repeat(100_000));
        let e = from_slice::<Outer>(format!("{{\"gains\": [{{\"kp\": {nest}}}]}}").as_bytes())
            .unwrap_err();
        assert_eq!(e.path, "gains[0].kp", "{e}");
        let e = from_slice::<serde_json::Value>(nest.as_bytes()).unwrap_err();
        assert!(e.message.starts_with("recursion limit exceeded"), "{e}");
    }
}
