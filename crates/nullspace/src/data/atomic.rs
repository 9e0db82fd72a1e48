//! Atomic file output: a file appears complete or not at all (temporary file, then rename).

use crate::error::{Error, Result};
use std::io::Write;
use std::path::Path;

/// Writes `path` by calling `fill` on a temporary file in the same directory and renaming it into
/// place only when `fill` succeeded; on any error nothing is left behind.
pub fn write_atomic(
    path: &Path,
    fill: impl FnOnce(&mut std::io::BufWriter<&mut std::fs::File>) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => std::path::PathBuf::from("."),
    };
    if path.is_dir() {
        return Err(Error::io(path, "is a directory"));
    }
    if !dir.is_dir() {
        return Err(Error::io(path, format!("output directory '{}' does not exist", dir.display())));
    }
    let mut tmp = tempfile::Builder::new()
        .prefix(".nullspace-")
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(|e| Error::io(path, format!("cannot create output file: {e}")))?;
    {
        let file = tmp.as_file_mut();
        let mut w = std::io::BufWriter::new(file);
        fill(&mut w)?;
        w.flush().map_err(|e| Error::io(path, e))?;
    }
    // tempfile creates 0600 files; give the output the permissions of an ordinary new file.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let _ = tmp.as_file().set_permissions(std::fs::Permissions::from_mode(0o644));
    }
    tmp.persist(path).map_err(|e| Error::io(path, e.error))?;
    Ok(())
}

/// An error when the output `out` is one of the `inputs` (the same file by another name too): the
/// atomic rename would replace the user's data with the result.
pub fn check_not_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    let Ok(o) = std::fs::canonicalize(out) else {
        return Ok(()); // does not exist yet, so it is no input
    };
    for input in inputs {
        if std::fs::canonicalize(input).is_ok_and(|i| i == o) {
            return Err(Error::io(
                out,
                format!("the output would overwrite the input '{}'; choose another output path", input.display()),
            ));
        }
    }
    Ok(())
}

/// Writes a string to `path` atomically.
pub fn write_string_atomic(path: &Path, s: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(s.as_bytes()).map_err(|e| Error::io(path, e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        let r = write_atomic(&p, |_| Err(Error::Invalid("boom".into())));
        assert!(r.is_err());
        assert!(!p.exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_string_atomic(&p, "ok").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "ok");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o644);
        }
        let e = write_string_atomic(&dir.path().join("missing/x.txt"), "x").unwrap_err().to_string();
        assert!(e.contains("output directory") && e.contains("does not exist"), "{e}");
    }

    #[test]
    fn an_output_may_not_be_an_input() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.npz");
        std::fs::write(&a, "x").unwrap();
        let again = dir.path().join(".").join("a.npz");
        assert!(check_not_input(&again, &[Path::new("other"), &a]).is_err());
        assert!(check_not_input(&dir.path().join("b.json"), &[&a]).is_ok());
        assert!(check_not_input(&a, &[&dir.path().join("c.npz")]).is_ok());
    }
}
