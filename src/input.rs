//! Reading the text files users give the library and the CLI (scenes,
//! programs, families, instruction lists), with bounded time and memory and
//! an error that names the file: a missing file, a directory, an empty or
//! binary file, a file or a line past the size limits.
//!
//! ```
//! let dir = std::env::temp_dir();
//! let e = hal::input::read_text(&dir).unwrap_err();
//! assert!(e.to_string().ends_with("is a directory, not a file"));
//! ```

use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};

/// The largest file [`read_text`] reads: 64 MiB.
pub const MAX_FILE_BYTES: u64 = 64 << 20;

/// The longest line [`read_lines`] reads: 16 MiB.
pub const MAX_LINE_BYTES: usize = 16 << 20;

/// A file that cannot be read as text.
#[derive(Debug, thiserror::Error, miette::Diagnostic)]
#[diagnostic(code(hal::input))]
pub enum InputError {
    /// the operating system's error (no such file, no permission, …)
    #[error("cannot read {}: {error}", path.display())]
    Io {
        /// the file
        path: PathBuf,
        /// why
        error: std::io::Error,
    },
    /// a directory where a file was expected
    #[error("{} is a directory, not a file", path.display())]
    Directory {
        /// the directory
        path: PathBuf,
    },
    /// nothing but blanks
    #[error("{} is empty", path.display())]
    Empty {
        /// the file
        path: PathBuf,
    },
    /// larger than [`MAX_FILE_BYTES`]
    #[error("{} is {bytes} bytes; at most {} are read", path.display(), MAX_FILE_BYTES)]
    TooLarge {
        /// the file
        path: PathBuf,
        /// its size
        bytes: u64,
    },
    /// a line longer than [`MAX_LINE_BYTES`]
    #[error("{}:{line}: the line is longer than {} bytes", path.display(), MAX_LINE_BYTES)]
    LineTooLong {
        /// the file
        path: PathBuf,
        /// 1-based line number
        line: usize,
    },
    /// bytes that are not UTF-8 text (a binary file)
    #[error("{}:{line}:{column}: not UTF-8 text (a binary file?)", path.display())]
    NotText {
        /// the file
        path: PathBuf,
        /// 1-based line of the first bad byte
        line: usize,
        /// 1-based byte column of the first bad byte
        column: usize,
    },
}

fn io(path: &Path, error: std::io::Error) -> InputError {
    InputError::Io { path: path.to_path_buf(), error }
}

/// The file's metadata, refusing a directory.
fn file(path: &Path) -> Result<std::fs::Metadata, InputError> {
    match std::fs::metadata(path) {
        Ok(m) if m.is_dir() => Err(InputError::Directory { path: path.to_path_buf() }),
        Ok(m) => Ok(m),
        Err(e) => Err(io(path, e)),
    }
}

impl InputError {
    /// What is wrong, without the file's name (for errors that name it already).
    pub fn reason(&self) -> String {
        match self {
            InputError::Io { error, .. } => error.to_string(),
            InputError::Directory { .. } => "a directory, not a file".into(),
            InputError::Empty { .. } => "the file is empty".into(),
            InputError::TooLarge { bytes, .. } => {
                format!("the file is {bytes} bytes; at most {MAX_FILE_BYTES} are read")
            }
            InputError::LineTooLong { line, .. } => format!("line {line} is longer than {MAX_LINE_BYTES} bytes"),
            InputError::NotText { .. } => "not UTF-8 text (a binary file?)".into(),
        }
    }
}

/// UTF-8 text of `bytes`, or where the first bad byte is (`line` is the
/// 1-based line number of the first line in `bytes`).
fn text_of(path: &Path, bytes: Vec<u8>, line: usize) -> Result<String, InputError> {
    String::from_utf8(bytes).map_err(|e| {
        let bad = e.utf8_error().valid_up_to();
        let before = &e.as_bytes()[..bad];
        let newlines = before.iter().filter(|&&b| b == b'\n').count();
        let column = bad - before.iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1) + 1;
        InputError::NotText { path: path.to_path_buf(), line: line + newlines, column }
    })
}

/// The whole text of a file of at most [`MAX_FILE_BYTES`], which must not be
/// empty (nor only blanks).
pub fn read_text(path: &Path) -> Result<String, InputError> {
    let meta = file(path)?;
    if meta.len() > MAX_FILE_BYTES {
        return Err(InputError::TooLarge { path: path.to_path_buf(), bytes: meta.len() });
    }
    let f = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut bytes = Vec::new();
    // (a file that grows, or a device without a size: read one byte past the
    // limit, to tell a file at the limit from a longer one)
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(|e| io(path, e))?;
    if bytes.len() as u64 > MAX_FILE_BYTES {
        let size = std::fs::metadata(path).map_or(bytes.len() as u64, |m| m.len());
        return Err(InputError::TooLarge { path: path.to_path_buf(), bytes: size });
    }
    let text = text_of(path, bytes, 1)?;
    if text.trim().is_empty() {
        return Err(InputError::Empty { path: path.to_path_buf() });
    }
    Ok(text)
}

/// The non-blank lines of a file, with their 1-based line numbers; each line
/// at most [`MAX_LINE_BYTES`]. A file without any is [`InputError::Empty`].
pub fn read_lines(path: &Path) -> Result<Vec<(usize, String)>, InputError> {
    file(path)?;
    let f = std::fs::File::open(path).map_err(|e| io(path, e))?;
    let mut r = std::io::BufReader::new(f);
    let mut out = Vec::new();
    let mut buf = Vec::new();
    for line in 1.. {
        buf.clear();
        let n = (&mut r).take(MAX_LINE_BYTES as u64 + 1).read_until(b'\n', &mut buf).map_err(|e| io(path, e))?;
        if n == 0 {
            break;
        }
        if buf.last() == Some(&b'\n') {
            buf.pop();
        } else if buf.len() > MAX_LINE_BYTES {
            return Err(InputError::LineTooLong { path: path.to_path_buf(), line });
        }
        if buf.last() == Some(&b'\r') {
            buf.pop();
        }
        let text = text_of(path, std::mem::take(&mut buf), line)?;
        if !text.trim().is_empty() {
            out.push((line, text));
        }
    }
    if out.is_empty() {
        return Err(InputError::Empty { path: path.to_path_buf() });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_of_bad_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = |name: &str, bytes: &[u8]| {
            let p = dir.path().join(name);
            std::fs::write(&p, bytes).unwrap();
            p
        };
        let missing = dir.path().join("missing.json");
        assert!(matches!(read_text(&missing), Err(InputError::Io { .. })));
        assert!(matches!(read_lines(dir.path()), Err(InputError::Directory { .. })));
        let empty = p("empty.txt", b" \n\t\n");
        assert_eq!(read_text(&empty).unwrap_err().to_string(), format!("{} is empty", empty.display()));
        assert!(matches!(read_lines(&empty), Err(InputError::Empty { .. })));
        let bin = p("bin", b"ok\nab\xff\xfe");
        assert!(matches!(read_text(&bin), Err(InputError::NotText { line: 2, column: 3, .. })));
        assert!(matches!(read_lines(&bin), Err(InputError::NotText { line: 2, column: 3, .. })));
        let lines = p("lines.txt", b"one\r\n\ntwo");
        assert_eq!(read_lines(&lines).unwrap(), vec![(1, "one".into()), (3, "two".into())]);
    }
}
