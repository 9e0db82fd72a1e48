//! The one input mechanism: every file a command reads is a regular file within documented size
//! limits, and sizes a file declares (the shape of an `.npy` member, an archive's decompressed
//! size, a CSV's width and line length) are checked against its real size before anything is
//! allocated for them (docs/robustness.md, "Limits").
//!
//! The limits, each raised with an environment variable:
//! - `NULLSPACE_MAX_INPUT_MB` (default 4096): the size of an input file and the decompressed
//!   size of an `.npz` archive, in MiB;
//! - `NULLSPACE_MAX_INFLATION` (default 100): how many times its own size an `.npz` may inflate
//!   to (archives below 16 MiB decompressed are always accepted);
//! - `NULLSPACE_MAX_COLUMNS` (default 10 000): the columns of a CSV file;
//! - `NULLSPACE_MAX_LINE_KB` (default 1024): the length of a CSV line, in KiB.

use crate::error::{Error, Result};
use std::io::Read;
use std::path::Path;

/// Input size limits (see the module documentation for their variables and defaults).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limits {
    /// Largest input file and decompressed `.npz`, bytes.
    pub max_bytes: u64,
    /// Largest ratio of an `.npz`'s decompressed size to its file size.
    pub max_inflation: u64,
    /// Most CSV columns.
    pub max_columns: usize,
    /// Longest CSV line, bytes.
    pub max_line: usize,
}

/// Decompressed archives up to this size are accepted whatever their compression ratio.
const INFLATION_FLOOR: u64 = 16 << 20;

fn env_limit(name: &str, default: u64) -> Result<u64> {
    match std::env::var(name) {
        Err(_) => Ok(default),
        Ok(v) => match v.trim().parse::<u64>() {
            Ok(n) if n > 0 => Ok(n),
            _ => Err(Error::Invalid(format!("{name}='{v}': expected a positive integer"))),
        },
    }
}

impl Limits {
    /// The limits from the environment variables, with their defaults; a variable that is not
    /// a positive integer is an error.
    pub fn from_env() -> Result<Limits> {
        Ok(Limits {
            max_bytes: env_limit("NULLSPACE_MAX_INPUT_MB", 4096)?.saturating_mul(1 << 20),
            max_inflation: env_limit("NULLSPACE_MAX_INFLATION", 100)?,
            max_columns: usize::try_from(env_limit("NULLSPACE_MAX_COLUMNS", 10_000)?).unwrap_or(usize::MAX),
            max_line: usize::try_from(env_limit("NULLSPACE_MAX_LINE_KB", 1024)?.saturating_mul(1024))
                .unwrap_or(usize::MAX),
        })
    }
}

fn mib(bytes: u64) -> String {
    format!("{:.1} MiB", bytes as f64 / (1u64 << 20) as f64)
}

/// Checks that `path` is a regular file within the size limit (a FIFO, a device such as
/// `/dev/zero` or a directory is refused) and returns its size.
pub fn check_file(path: &Path) -> Result<u64> {
    let meta = std::fs::metadata(path).map_err(|e| Error::io(path, e))?;
    if meta.is_dir() {
        return Err(Error::io(path, "is a directory, not a file"));
    }
    if !meta.is_file() {
        return Err(Error::io(path, "is not a regular file (a FIFO or device?): inputs must be files"));
    }
    let limits = Limits::from_env()?;
    if meta.len() > limits.max_bytes {
        return Err(Error::io(
            path,
            format!(
                "is {}, above the input limit of {} (raise it with NULLSPACE_MAX_INPUT_MB)",
                mib(meta.len()),
                mib(limits.max_bytes)
            ),
        ));
    }
    Ok(meta.len())
}

/// Opens an input file after [`check_file`].
pub fn open(path: &Path) -> Result<std::fs::File> {
    check_file(path)?;
    std::fs::File::open(path).map_err(|e| Error::io(path, e))
}

/// Reads a whole input file after [`check_file`] (never more than its checked size, should it
/// grow meanwhile).
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let size = check_file(path)?;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let mut bytes = Vec::with_capacity(usize::try_from(size).unwrap_or(0));
    f.take(size).read_to_end(&mut bytes).map_err(|e| Error::io(path, e))?;
    Ok(bytes)
}

/// Reads at most `n` leading bytes of an input file (to tell what kind of file it is).
pub fn read_head(path: &Path, n: u64) -> Vec<u8> {
    let mut head = Vec::new();
    if check_file(path).is_ok() {
        if let Ok(f) = std::fs::File::open(path) {
            let _ = f.take(n).read_to_end(&mut head);
        }
    }
    head
}

/// Checks a CSV file's content against the limits: its longest line and the columns of its
/// header row (counted as the commas of the first line, quoted or not: an upper bound).
pub fn check_csv(bytes: &[u8], path: &Path) -> Result<()> {
    let limits = Limits::from_env()?;
    let mut row = 0usize;
    for line in bytes.split(|&b| b == b'\n') {
        row += 1;
        if line.len() > limits.max_line {
            return Err(Error::parse(
                path,
                Some(row),
                format!(
                    "the line is {} KiB long, above the limit of {} KiB (raise it with NULLSPACE_MAX_LINE_KB)",
                    line.len() / 1024,
                    limits.max_line / 1024
                ),
            ));
        }
    }
    let first = bytes.split(|&b| b == b'\n').next().unwrap_or(&[]);
    let columns = first.iter().filter(|&&b| b == b',').count() + 1;
    if columns > limits.max_columns {
        return Err(Error::parse(
            path,
            Some(1),
            format!(
                "the header has {columns} columns, above the limit of {} (raise it with NULLSPACE_MAX_COLUMNS)",
                limits.max_columns
            ),
        ));
    }
    Ok(())
}

/// What an `.npy` header declares: the element size in bytes (`None` for types without a fixed
/// size, e.g. objects) and the shape.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NpyHeader {
    /// Bytes per element.
    pub item_size: Option<u64>,
    /// The declared shape.
    pub shape: Vec<u64>,
    /// Bytes of magic, version, length and header dictionary before the data.
    pub header_len: u64,
}

/// The value text of `key` in a numpy header dictionary (`{'descr': '<f8', 'shape': (3, 2), …}`).
fn dict_value<'a>(dict: &'a str, key: &str) -> Option<&'a str> {
    let at = dict.find(&format!("'{key}'")).or_else(|| dict.find(&format!("\"{key}\"")))?;
    let rest = dict[at + key.len() + 2..].trim_start().strip_prefix(':')?.trim_start();
    if let Some(r) = rest.strip_prefix('(') {
        return r.find(')').map(|e| &r[..e]);
    }
    if let Some(q) = rest.chars().next().filter(|c| *c == '\'' || *c == '"') {
        let r = &rest[1..];
        return r.find(q).map(|e| &r[..e]);
    }
    rest.find([',', '}']).map(|e| rest[..e].trim())
}

/// Parses the header of an `.npy` file (format versions 1 to 3) from its first bytes; an error
/// in one line when it is malformed (e.g. a shape `(3*3,)`).
pub fn parse_npy_header(head: &[u8]) -> std::result::Result<NpyHeader, String> {
    if !head.starts_with(b"\x93NUMPY") || head.len() < 10 {
        return Err("not an .npy array (no \\x93NUMPY magic)".into());
    }
    let (len, start) = match head[6] {
        1 => (u64::from(u16::from_le_bytes([head[8], head[9]])), 10u64),
        2 | 3 if head.len() >= 12 => (u64::from(u32::from_le_bytes([head[8], head[9], head[10], head[11]])), 12u64),
        v => return Err(format!("unsupported .npy format version {v}")),
    };
    let end = start + len;
    let dict = head
        .get(start as usize..end as usize)
        .ok_or_else(|| "the .npy header is truncated".to_string())
        .and_then(|b| std::str::from_utf8(b).map_err(|_| "the .npy header is not text".to_string()))?;
    let shape_text =
        dict_value(dict, "shape").ok_or_else(|| format!("the .npy header has no shape: {}", clip(dict)))?;
    let mut shape = Vec::new();
    for part in shape_text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let d = part.trim_end_matches('L').parse::<u64>().map_err(|_| {
            format!("the .npy header's shape ({}) is not a tuple of non-negative integers", clip(shape_text))
        })?;
        shape.push(d);
    }
    let descr = dict_value(dict, "descr").ok_or_else(|| format!("the .npy header has no descr: {}", clip(dict)))?;
    let code = descr.trim_start_matches(['<', '>', '|', '=']);
    let item_size = match code.chars().next() {
        Some('f' | 'i' | 'u' | 'c' | 'b') => code[1..].parse::<u64>().ok(),
        _ => None,
    };
    Ok(NpyHeader { item_size, shape, header_len: end })
}

fn clip(s: &str) -> String {
    super::csv::clip(s)
}

/// Checks an `.npz` archive before any array is read: the decompressed size of all members
/// against the limits, and every `.npy` member's declared shape against the bytes it holds.
pub fn check_npz(path: &Path) -> Result<()> {
    let size = check_file(path)?;
    let limits = Limits::from_env()?;
    let f = std::fs::File::open(path).map_err(|e| Error::io(path, e))?;
    let Ok(mut zip) = zip::ZipArchive::new(f) else {
        return Ok(()); // not a zip: the reader says what it is
    };
    let mut total: u64 = 0;
    for i in 0..zip.len() {
        let m = zip.by_index_raw(i).map_err(|e| Error::parse(path, None, e))?;
        total = total.saturating_add(m.size());
    }
    let allowed = limits.max_bytes.min(size.saturating_mul(limits.max_inflation).max(INFLATION_FLOOR));
    if total > allowed {
        let which = if allowed == limits.max_bytes {
            "the input limit (raise it with NULLSPACE_MAX_INPUT_MB)".to_string()
        } else {
            format!("{}× its file size (raise it with NULLSPACE_MAX_INFLATION)", limits.max_inflation)
        };
        return Err(Error::parse(path, None, format!("the archive inflates to {}, above {which}", mib(total))));
    }
    for i in 0..zip.len() {
        let mut m = zip.by_index(i).map_err(|e| Error::parse(path, None, e))?;
        let name = m.name().trim_end_matches(".npy").to_string();
        let declared = m.size();
        let mut head = Vec::new();
        (&mut m)
            .take(12)
            .read_to_end(&mut head)
            .map_err(|e| Error::parse(path, None, format!("array '{name}': {e}")))?;
        if !head.starts_with(b"\x93NUMPY") {
            continue; // not an .npy member: the reader says so when it is asked for
        }
        let want = match head.get(6) {
            Some(1) => head.get(8..10).map_or(0, |b| u64::from(u16::from_le_bytes([b[0], b[1]]))) + 10,
            _ => head.get(8..12).map_or(0, |b| u64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))) + 12,
        };
        if want > declared {
            return Err(Error::parse(path, None, format!("array '{name}': the .npy header is truncated")));
        }
        (&mut m)
            .take(want - head.len() as u64)
            .read_to_end(&mut head)
            .map_err(|e| Error::parse(path, None, format!("array '{name}': {e}")))?;
        let h = parse_npy_header(&head).map_err(|e| Error::parse(path, None, format!("array '{name}': {e}")))?;
        let Some(item) = h.item_size else { continue };
        let bytes = h.shape.iter().try_fold(item, |acc, &d| acc.checked_mul(d));
        let held = declared - h.header_len;
        if bytes != Some(held) {
            let shape: Vec<String> = h.shape.iter().map(u64::to_string).collect();
            let need = bytes.map_or("more than 2^64".to_string(), |b| format!("{b}"));
            return Err(Error::parse(
                path,
                None,
                format!(
                    "array '{name}' declares shape ({}) of {need} bytes but holds {held} bytes: the file is corrupt",
                    shape.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(dict: &str) -> Vec<u8> {
        let mut v = b"\x93NUMPY\x01\x00".to_vec();
        v.extend_from_slice(&(dict.len() as u16).to_le_bytes());
        v.extend_from_slice(dict.as_bytes());
        v
    }

    #[test]
    fn npy_headers_are_parsed() {
        let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (3, 2), }\n";
        let h = parse_npy_header(&header(dict)).unwrap();
        assert_eq!(h, NpyHeader { item_size: Some(8), shape: vec![3, 2], header_len: 10 + dict.len() as u64 });
        let h = parse_npy_header(&header("{'descr': '|u1', 'fortran_order': False, 'shape': (7,), }")).unwrap();
        assert_eq!((h.item_size, h.shape), (Some(1), vec![7]));
        let h = parse_npy_header(&header("{'descr': '<c16', 'shape': (), }")).unwrap();
        assert_eq!((h.item_size, h.shape), (Some(16), vec![]));
        let e = parse_npy_header(&header("{'descr': '<f8', 'shape': (3*3,), }")).unwrap_err();
        assert!(e.contains("not a tuple") && !e.contains('\n'), "{e}");
        assert!(parse_npy_header(b"PK\x03\x04").is_err());
    }

    #[test]
    fn special_files_and_directories_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_bytes(dir.path()).unwrap_err().to_string();
        assert!(e.contains("is a directory"), "{e}");
        #[cfg(unix)]
        {
            let e = read_bytes(Path::new("/dev/zero")).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let f = dir.path().join("a.csv");
        std::fs::write(&f, "x0,u0\n1,2\n").unwrap();
        assert_eq!(read_bytes(&f).unwrap(), b"x0,u0\n1,2\n");
        check_csv(b"x0,u0\n1,2\n", &f).unwrap();
        let wide = format!("{}\n", vec!["c"; 20_000].join(","));
        let e = check_csv(wide.as_bytes(), &f).unwrap_err().to_string();
        assert!(e.contains("20000 columns") && e.contains("NULLSPACE_MAX_COLUMNS"), "{e}");
    }
}
