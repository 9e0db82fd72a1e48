//! The one output mechanism of every command: files and directories appear complete or not at
//! all, and only paths the tool owns are ever replaced or deleted (docs/robustness.md).
//!
//! - A file is written to a temporary `.nullspace-<pid>-<random>-i<inode>.tmp` in its target
//!   directory, fsynced, given the mode of the file it replaces, renamed into place, and the
//!   directory is fsynced. An existing path that is not a regular file (a directory, FIFO or
//!   device) is refused.
//! - A directory (a model bundle, the `demo` output) is built aside as
//!   `.nullspace-<pid>-<random>-i<inode>[-i<old inode>].tmpdir` and swapped into place
//!   (`renameat2(RENAME_EXCHANGE)` where the kernel has it). An existing directory is replaced
//!   only when it is recognised by the format tag of its marker file and holds nothing but the
//!   files of that format.
//! - Temporaries left by a killed run are removed by the next write into the same directory,
//!   and only those this tool made: the pid in the name is dead *and* the entry's inode is one
//!   the name records (a user's file of a matching name, copied or created, has another; the
//!   instant between creating a temporary and naming it leaves it empty, and only an empty one
//!   is removed then); never one of the command's inputs ([`check_not_input`] records them).
//! - [`check_output`] refuses an output that is, is inside or contains one of the inputs.
//! - Replacing an existing output is allowed; [`take_replaced`] lists the paths replaced so far,
//!   which the CLI prints as a `note:` line.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Prefix of every temporary this module creates.
const PREFIX: &str = ".nullspace-";

/// Outputs that replaced an existing file or directory, in order (for the CLI's notes).
static REPLACED: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Every input the outputs were checked against: never removed as stale.
static INPUTS: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// `(device, inode)` of `meta` (unix; elsewhere none, and nothing is ever removed as stale).
fn file_id(meta: &std::fs::Metadata) -> Option<(u64, u64)> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        Some((meta.dev(), meta.ino()))
    }
    #[cfg(not(unix))]
    {
        let _ = meta;
        None
    }
}

/// The outputs replaced since the last call (each had existed before it was written).
pub fn take_replaced() -> Vec<PathBuf> {
    REPLACED.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
}

fn note_replaced(path: &Path) {
    if let Ok(mut v) = REPLACED.lock() {
        v.push(path.to_path_buf());
    }
}

/// A directory format: the marker file whose JSON `"format"` is `tag`, and every file name a
/// directory of this format may hold.
#[derive(Debug, Clone, Copy)]
pub struct DirFormat {
    /// What the directory is, for messages ("model bundle").
    pub name: &'static str,
    /// The marker file, written by the tool (e.g. `bundle.json`).
    pub marker: &'static str,
    /// The marker's `"format"` value.
    pub tag: &'static str,
    /// The names of every file the format holds; any other entry is foreign.
    pub files: &'static [&'static str],
}

impl DirFormat {
    /// True when `dir`'s marker file is a JSON object whose `"format"` is [`DirFormat::tag`].
    fn recognises(&self, dir: &Path) -> bool {
        let marker = dir.join(self.marker);
        let small = super::input::check_file(&marker).is_ok_and(|size| size < (1 << 20));
        small
            && super::input::read_bytes(&marker)
                .ok()
                .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
                .is_some_and(|v| v.get("format").and_then(|f| f.as_str()) == Some(self.tag))
    }

    /// An error unless the existing `dir` is empty or a directory of this format holding only its
    /// files.
    fn check_replaceable(&self, dir: &Path) -> Result<()> {
        let meta = std::fs::symlink_metadata(dir).map_err(|e| Error::io(dir, e))?;
        if !meta.is_dir() {
            return Err(Error::io(
                dir,
                format!("exists and is not a directory: not replacing it with a {}", self.name),
            ));
        }
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        let (mut foreign, mut count) = (Vec::new(), 0usize);
        for e in entries {
            let e = e.map_err(|e| Error::io(dir, e))?;
            count += 1;
            let name = e.file_name().to_string_lossy().into_owned();
            let own = self.files.contains(&name.as_str()) && e.file_type().is_ok_and(|t| t.is_file());
            if !own {
                foreign.push(name);
            }
        }
        if !foreign.is_empty() {
            foreign.sort();
            let more = if foreign.len() > 3 { format!(" and {} more", foreign.len() - 3) } else { String::new() };
            foreign.truncate(3);
            return Err(Error::io(
                dir,
                format!(
                    "holds files that are not part of a {} ({}{more}): not replacing it, they would be lost; move \
                     them or choose another output directory",
                    self.name,
                    foreign.join(", ")
                ),
            ));
        }
        if count > 0 && !self.recognises(dir) {
            return Err(Error::io(
                dir,
                format!(
                    "exists and is not a {} written by nullspace (no {} with format '{}'): not replacing it; choose \
                     another output directory",
                    self.name, self.marker, self.tag
                ),
            ));
        }
        Ok(())
    }
}

/// The directory `path` is in (`.` for a bare file name).
fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// What an existing non-regular path is, for messages.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_char_device() || t.is_block_device() {
            return "a device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if meta.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// `path` made absolute with symbolic links resolved, also when it does not exist yet (its
/// directory is resolved and the name appended; or, when that is missing too, made absolute as
/// written).
fn resolved(path: &Path) -> Option<PathBuf> {
    if let Ok(p) = std::fs::canonicalize(path) {
        return Some(p);
    }
    let name = path.file_name()?;
    match std::fs::canonicalize(parent_of(path)) {
        Ok(d) => Some(d.join(name)),
        Err(_) => std::path::absolute(path).ok(),
    }
}

/// Checks, before any work, that `out` can be written as a file: its directory exists, an
/// existing `out` is a regular file, and `out` is none of the `inputs`, nor inside one of them
/// (e.g. a file of an input bundle directory), by any path.
pub fn check_output(out: &Path, inputs: &[&Path]) -> Result<()> {
    check_parent(out)?;
    if let Ok(meta) = std::fs::metadata(out) {
        if !meta.is_file() {
            return Err(Error::io(
                out,
                format!("the output path is {}, not a regular file: not writing to it", kind_of(&meta)),
            ));
        }
    }
    check_not_input(out, inputs)
}

/// Checks, before any work, that `dir` can be written as a directory of `format`: its parent
/// exists, an existing `dir` is one of that format holding only its files, and `dir` neither is
/// nor contains nor lies inside one of the `inputs`.
pub fn check_output_dir(dir: &Path, format: &DirFormat, inputs: &[&Path]) -> Result<()> {
    check_parent(dir)?;
    if std::fs::symlink_metadata(dir).is_ok() {
        format.check_replaceable(dir)?;
    }
    check_not_input(dir, inputs)
}

fn check_parent(out: &Path) -> Result<()> {
    let dir = parent_of(out);
    if !dir.is_dir() {
        return Err(Error::io(out, format!("output directory '{}' does not exist", dir.display())));
    }
    Ok(())
}

/// An error when the output `out` is, is inside or contains one of the `inputs` (the same file
/// by another name too): writing it would replace or delete the user's data.
pub fn check_not_input(out: &Path, inputs: &[&Path]) -> Result<()> {
    if let Ok(mut known) = INPUTS.lock() {
        known.extend(inputs.iter().map(|i| i.to_path_buf()));
    }
    let Some(o) = resolved(out) else {
        return Ok(());
    };
    for input in inputs.iter().filter(|i| !i.as_os_str().is_empty()) {
        let Ok(i) = std::fs::canonicalize(input) else { continue };
        let how = if i == o {
            "would overwrite the input"
        } else if o.starts_with(&i) {
            "is inside the input"
        } else if i.starts_with(&o) {
            "contains the input"
        } else {
            continue;
        };
        return Err(Error::io(out, format!("the output {how} '{}'; choose another output path", input.display())));
    }
    Ok(())
}

/// An error when two of the `outputs` are the same path or one lies inside another (e.g.
/// `learn --out b --json b`): checked before any work, so nothing is written.
pub fn check_distinct(outputs: &[&Path]) -> Result<()> {
    for (k, a) in outputs.iter().enumerate() {
        for b in &outputs[k + 1..] {
            let (Some(ra), Some(rb)) = (resolved(a), resolved(b)) else { continue };
            if ra.starts_with(&rb) || rb.starts_with(&ra) {
                return Err(Error::io(
                    b,
                    format!(
                        "is the same output path as '{}' (or inside it): give each output its own path",
                        a.display()
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// True when no process has the id `pid` (so a temporary named after it is stale).
fn pid_is_dead(pid: u32) -> bool {
    #[cfg(unix)]
    {
        let Ok(p) = libc::pid_t::try_from(pid) else { return false };
        // SAFETY: kill with signal 0 only checks whether the process exists.
        let r = unsafe { libc::kill(p, 0) };
        r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        false
    }
}

/// Suffixes of the temporaries: a file, a directory being built, an old directory moved aside.
const SUFFIXES: [&str; 3] = [".tmp", ".tmpdir", ".old"];

/// The pid and the inodes recorded in a temporary's name
/// `.nullspace-<pid>-<random>[-i<inode>…](.tmp|.tmpdir|.old)`.
fn temp_name(name: &str) -> Option<(u32, Vec<u64>)> {
    let rest = name.strip_prefix(PREFIX)?;
    let stem = SUFFIXES.iter().find_map(|s| rest.strip_suffix(s))?;
    let mut parts = stem.split('-');
    let pid = parts.next()?.parse().ok()?;
    parts.next().filter(|r| !r.is_empty())?;
    let inodes = parts.map(|t| t.strip_prefix('i')?.parse().ok()).collect::<Option<Vec<u64>>>()?;
    Some((pid, inodes))
}

/// Removes the temporaries in `dir` that a process no longer running left behind, and only
/// those this tool made: the entry's inode is one its name records, or it is an empty file or
/// directory named as a temporary before it was tagged (`tag_temporary`). Symbolic links,
/// other files and the command's inputs are never touched.
pub fn clean_stale(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let me = std::process::id();
    // the inputs as they are now (an inode of a deleted one may be reused)
    let inputs: Vec<(u64, u64)> = INPUTS
        .lock()
        .map(|v| v.iter().filter_map(|i| std::fs::metadata(i).ok().as_ref().and_then(file_id)).collect())
        .unwrap_or_default();
    for e in entries.flatten() {
        let name = e.file_name();
        let Some((pid, inodes)) = temp_name(&name.to_string_lossy()) else { continue };
        if pid == me || !pid_is_dead(pid) {
            continue;
        }
        let path = e.path();
        let Ok(meta) = std::fs::symlink_metadata(&path) else { continue };
        let Some(id) = file_id(&meta) else { continue };
        if inputs.contains(&id) {
            continue;
        }
        let owned = inodes.contains(&id.1);
        let _ = if meta.is_dir() && owned {
            std::fs::remove_dir_all(&path)
        } else if meta.is_dir() && inodes.is_empty() {
            std::fs::remove_dir(&path) // fails unless empty
        } else if meta.is_file() && (owned || (inodes.is_empty() && meta.len() == 0)) {
            std::fs::remove_file(&path)
        } else {
            Ok(())
        };
    }
}

/// Renames the fresh temporary `path` (`….<suffix>`, named by `tempfile`) to record the inodes
/// `inodes` in its name, so that [`clean_stale`] can tell it from a user's file; never replaces
/// an existing path. Returns the new path.
fn tag_temporary(path: &Path, inodes: &[u64]) -> std::io::Result<PathBuf> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let (stem, suffix) = SUFFIXES
        .iter()
        .find_map(|s| name.strip_suffix(s).map(|stem| (stem.to_string(), *s)))
        .ok_or_else(|| std::io::Error::other("not a temporary's name"))?;
    let tags: String = inodes.iter().map(|i| format!("-i{i}")).collect();
    let new = path.with_file_name(format!("{stem}{tags}{suffix}"));
    rename_no_replace(path, &new)?;
    Ok(new)
}

/// `rename(from, to)` that fails when `to` exists (`renameat2(RENAME_NOREPLACE)` on Linux).
fn rename_no_replace(from: &Path, to: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    {
        use std::os::unix::ffi::OsStrExt;
        let (Ok(a), Ok(b)) =
            (std::ffi::CString::new(from.as_os_str().as_bytes()), std::ffi::CString::new(to.as_os_str().as_bytes()))
        else {
            return Err(std::io::Error::other("a path with a NUL byte"));
        };
        // SAFETY: two valid NUL-terminated paths; renameat2 does not keep them.
        let r = unsafe {
            libc::syscall(
                libc::SYS_renameat2,
                libc::AT_FDCWD,
                a.as_ptr(),
                libc::AT_FDCWD,
                b.as_ptr(),
                libc::RENAME_NOREPLACE,
            )
        };
        if r == 0 {
            return Ok(());
        }
        let e = std::io::Error::last_os_error();
        // file systems without renameat2 flags: the check below
        if !matches!(e.raw_os_error(), Some(libc::EINVAL) | Some(libc::ENOSYS)) {
            return Err(e);
        }
    }
    if std::fs::symlink_metadata(to).is_ok() {
        return Err(std::io::Error::from(std::io::ErrorKind::AlreadyExists));
    }
    std::fs::rename(from, to)
}

/// A temporary file of [`write_atomic`] in `dir`, its name tagged with its inode.
fn tagged_tempfile(dir: &Path) -> std::io::Result<tempfile::NamedTempFile> {
    let tmp = tempfile::Builder::new().prefix(&temp_prefix()).suffix(".tmp").tempfile_in(dir)?;
    let (file, path) = tmp.into_parts();
    let inode = file.metadata().ok().as_ref().and_then(file_id).map(|(_, i)| i);
    let tagged = tag_temporary(&path, &inode.into_iter().collect::<Vec<_>>())?;
    // the untagged name is gone: only the tagged one is to be deleted on drop
    let _ = path.keep();
    Ok(tempfile::NamedTempFile::from_parts(file, tempfile::TempPath::try_from_path(tagged)?))
}

/// A temporary directory (`suffix` `.tmpdir` or `.old`) in `parent`, its name tagged with its
/// inode and `also` (the directory it will be exchanged with); deleted on drop unless kept.
struct TempDir {
    path: PathBuf,
    keep: bool,
}

impl TempDir {
    fn new_in(parent: &Path, suffix: &str, also: Option<u64>) -> std::io::Result<TempDir> {
        let made = tempfile::Builder::new().prefix(&temp_prefix()).suffix(suffix).tempdir_in(parent)?.keep();
        let mut inodes: Vec<u64> =
            std::fs::symlink_metadata(&made).ok().as_ref().and_then(file_id).map(|(_, i)| i).into_iter().collect();
        inodes.extend(also);
        match tag_temporary(&made, &inodes) {
            Ok(path) => Ok(TempDir { path, keep: false }),
            Err(e) => {
                let _ = std::fs::remove_dir(&made);
                Err(e)
            }
        }
    }

    fn path(&self) -> &Path {
        &self.path
    }

    /// Leaves the directory in place (it was renamed away).
    fn keep(mut self) {
        self.keep = true;
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_dir_all(&self.path);
        }
    }
}

/// The prefix of this process' temporaries, `.nullspace-<pid>-`.
fn temp_prefix() -> String {
    format!("{PREFIX}{}-", std::process::id())
}

/// fsyncs a directory, so that a rename in it survives a crash.
fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// A writer that remembers its first error and swallows every later write, so that a writer
/// finishing itself on drop (a zip archive) after an error neither prints nor writes more.
pub struct Sticky<'a> {
    inner: &'a mut std::fs::File,
    failed: bool,
}

impl Write for Sticky<'_> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        if self.failed {
            return Ok(buf.len());
        }
        self.inner.write(buf).inspect_err(|_| self.failed = true)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        if self.failed {
            return Ok(());
        }
        self.inner.flush().inspect_err(|_| self.failed = true)
    }
}

impl std::io::Seek for Sticky<'_> {
    fn seek(&mut self, pos: std::io::SeekFrom) -> std::io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// The writer [`write_atomic`] hands to its `fill`: buffered, onto the temporary file.
pub type OutputWriter<'a> = std::io::BufWriter<Sticky<'a>>;

/// Writes the file `path` by calling `fill` on a temporary file in the same directory, then
/// fsync and rename into place, only when `fill` succeeded; on any error nothing is left behind.
/// An existing `path` must be a regular file; it keeps its permission bits.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut OutputWriter<'_>) -> Result<()>) -> Result<()> {
    let dir = parent_of(path);
    check_parent(path)?;
    let existing = match std::fs::metadata(path) {
        Ok(m) if m.is_file() => Some(m),
        Ok(m) => {
            return Err(Error::io(
                path,
                format!("the output path is {}, not a regular file: not writing to it", kind_of(&m)),
            ))
        }
        Err(_) => None,
    };
    // A symbolic link to a regular file: write the file it points to, keep the link.
    let target =
        if existing.is_some() { std::fs::canonicalize(path).unwrap_or_else(|_| path.into()) } else { path.into() };
    let dir = if existing.is_some() { parent_of(&target) } else { dir };
    clean_stale(&dir);
    let mut tmp = tagged_tempfile(&dir).map_err(|e| Error::io(path, format!("cannot create output file: {e}")))?;
    {
        let file = tmp.as_file_mut();
        let mut w = std::io::BufWriter::new(Sticky { inner: file, failed: false });
        let filled = fill(&mut w);
        let flushed = w.flush();
        let failed = w.get_ref().failed;
        filled?;
        flushed.map_err(|e| Error::io(path, e))?;
        if failed {
            return Err(Error::io(path, "a write failed"));
        }
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // tempfile creates 0600 files: keep the old file's mode, else that of an ordinary new file.
        let mode = existing.as_ref().map_or(0o644, |m| m.permissions().mode() & 0o7777);
        let _ = tmp.as_file().set_permissions(std::fs::Permissions::from_mode(mode));
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, format!("cannot write the output file: {e}")))?;
    tmp.persist(&target).map_err(|e| Error::io(path, e.error))?;
    sync_dir(&dir);
    if existing.is_some() {
        note_replaced(path);
    }
    Ok(())
}

/// Writes a string to `path` atomically.
pub fn write_string_atomic(path: &Path, s: &str) -> Result<()> {
    write_atomic(path, |w| w.write_all(s.as_bytes()).map_err(|e| Error::io(path, e)))
}

/// Swaps two paths atomically; `false` when the file system or kernel cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> bool {
    use std::os::unix::ffi::OsStrExt;
    let (Ok(ca), Ok(cb)) =
        (std::ffi::CString::new(a.as_os_str().as_bytes()), std::ffi::CString::new(b.as_os_str().as_bytes()))
    else {
        return false;
    };
    // SAFETY: two valid NUL-terminated paths; renameat2 does not keep them.
    let r = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    r == 0
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> bool {
    false
}

/// A directory of a [`DirFormat`] being built aside: its files are written into
/// [`DirBuild::path`], and [`DirBuild::commit`] swaps it into the place of the target. Dropped
/// without a commit, it is deleted and the target is unchanged.
pub struct DirBuild {
    dir: PathBuf,
    format: DirFormat,
    tmp: TempDir,
    exists: bool,
}

impl DirBuild {
    /// Starts building `dir`: an existing `dir` must be a directory of `format` holding only its
    /// files (it is replaced on commit); stale temporaries of dead runs beside it are removed.
    pub fn begin(dir: &Path, format: &DirFormat) -> Result<DirBuild> {
        check_parent(dir)?;
        let old = std::fs::symlink_metadata(dir).ok();
        let exists = old.is_some();
        if exists {
            format.check_replaceable(dir)?;
        }
        let parent = parent_of(dir);
        clean_stale(&parent);
        // tagged with the old directory's inode too: after the exchange it holds that one
        let old_inode = old.as_ref().and_then(file_id).map(|(_, i)| i);
        let tmp = TempDir::new_in(&parent, ".tmpdir", old_inode)
            .map_err(|e| Error::io(dir, format!("cannot create the output directory: {e}")))?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o755));
        }
        Ok(DirBuild { dir: dir.to_path_buf(), format: *format, tmp, exists })
    }

    /// The temporary directory the files are written into.
    pub fn path(&self) -> &Path {
        self.tmp.path()
    }

    /// `e` as the user should read it: a file error inside the temporary directory names the
    /// output's path instead (`out/policy.json: No space left on device`), the temporary being
    /// gone once the build is dropped.
    pub fn in_output(&self, e: Error) -> Error {
        match e {
            Error::Io { path, message } => {
                let tmp = self.tmp.path().display().to_string();
                let path = match path.strip_prefix(&tmp) {
                    Some(rest) => format!("{}{rest}", self.dir.display()),
                    None => path,
                };
                Error::Io { path, message }
            }
            e => e,
        }
    }

    /// Puts the built directory in the place of the target, atomically where the kernel can
    /// swap two directories (`renameat2(RENAME_EXCHANGE)`), and deletes the old one.
    pub fn commit(self) -> Result<()> {
        let DirBuild { dir, format, tmp, exists } = self;
        let dir = dir.as_path();
        if !format.recognises(tmp.path()) {
            return Err(Error::Invalid(format!("internal: the new {} lacks its {}", format.name, format.marker)));
        }
        sync_dir(tmp.path());
        let parent = parent_of(dir);
        if !exists {
            std::fs::rename(tmp.path(), dir).map_err(|e| Error::io(dir, e))?;
            tmp.keep();
        } else if exchange(tmp.path(), dir) {
            // `tmp` now holds the old directory; dropping it deletes it.
            drop(tmp);
        } else {
            // No atomic exchange: move the old directory aside, the new one in, delete the old.
            let aside = TempDir::new_in(&parent, ".old", None).map_err(|e| Error::io(dir, e))?;
            let old = aside.path().join("old");
            std::fs::rename(dir, &old).map_err(|e| Error::io(dir, e))?;
            if let Err(e) = std::fs::rename(tmp.path(), dir) {
                let _ = std::fs::rename(&old, dir);
                return Err(Error::io(dir, e));
            }
            tmp.keep();
            drop(aside);
        }
        sync_dir(&parent);
        if exists {
            note_replaced(dir);
        }
        Ok(())
    }
}

/// Writes the directory `dir` of `format` atomically: `fill` writes its files into a
/// [`DirBuild`] beside it, which then takes the place of `dir`. On any error nothing is left
/// behind and an existing `dir` is unchanged.
pub fn write_dir_atomic(dir: &Path, format: &DirFormat, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let build = DirBuild::begin(dir, format)?;
    fill(build.path()).map_err(|e| build.in_output(e))?;
    build.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_inside_a_build_name_the_output() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("bundle");
        let e =
            write_dir_atomic(&out, &FMT, |t| Err(Error::io(t.join("a.txt"), "No space left on device"))).unwrap_err();
        assert_eq!(e.to_string(), format!("{}/a.txt: No space left on device", out.display()));
        assert!(!out.exists() && names(dir.path()).is_empty());
    }

    const FMT: DirFormat = DirFormat { name: "test bundle", marker: "m.json", tag: "t", files: &["m.json", "a.txt"] };

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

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
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o600)).unwrap();
            write_string_atomic(&p, "again").unwrap();
            assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o600, "mode kept");
            assert!(take_replaced().contains(&p));
        }
        let e = write_string_atomic(&dir.path().join("missing/x.txt"), "x").unwrap_err().to_string();
        assert!(e.contains("output directory") && e.contains("does not exist"), "{e}");
    }

    #[test]
    fn an_output_may_not_be_an_input_nor_inside_one() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.npz");
        std::fs::write(&a, "x").unwrap();
        let again = dir.path().join(".").join("a.npz");
        assert!(check_not_input(&again, &[Path::new("other"), &a]).is_err());
        assert!(check_not_input(&dir.path().join("b.json"), &[&a]).is_ok());
        assert!(check_not_input(&a, &[&dir.path().join("c.npz")]).is_ok());
        let bundle = dir.path().join("model");
        std::fs::create_dir(&bundle).unwrap();
        let e = check_output(&bundle.join("policy.json"), &[&bundle]).unwrap_err().to_string();
        assert!(e.contains("inside the input"), "{e}");
        let e = check_not_input(dir.path(), &[&a]).unwrap_err().to_string();
        assert!(e.contains("contains the input"), "{e}");
        let e = check_distinct(&[&bundle.join("x"), &bundle.join("./x")]).unwrap_err().to_string();
        assert!(e.contains("same output path"), "{e}");
        assert!(check_distinct(&[&bundle.join("x"), &bundle.join("y")]).is_ok());
    }

    #[cfg(unix)]
    #[test]
    fn special_files_are_refused() {
        let e = check_output(Path::new("/dev/null"), &[]).unwrap_err().to_string();
        assert!(e.contains("a device"), "{e}");
        let e = write_string_atomic(Path::new("/dev/null"), "x").unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let e = check_output(dir.path(), &[]).unwrap_err().to_string();
        assert!(e.contains("a directory"), "{e}");
    }

    #[test]
    fn stale_temporaries_of_dead_processes_are_removed_and_only_those() {
        let dir = tempfile::tempdir().unwrap();
        let at = |name: &str| dir.path().join(name);
        let ino = |p: &Path| file_id(&std::fs::symlink_metadata(p).unwrap()).unwrap().1;
        // A pid far above any pid_max is dead; our own pid is alive. A temporary of a dead run
        // is recognised by the inode its name records.
        let dead_pid = 2_000_000_000u32;
        let rename_tagged = |from: &Path, suffix: &str| {
            let tagged = at(&format!(".nullspace-{dead_pid}-abc-i{}{suffix}", ino(from)));
            std::fs::rename(from, &tagged).unwrap();
            tagged
        };
        std::fs::write(at("f"), "x").unwrap();
        let dead = rename_tagged(&at("f"), ".tmp");
        std::fs::create_dir(at("d")).unwrap();
        std::fs::write(at("d").join("f"), "x").unwrap();
        let dead_dir = rename_tagged(&at("d"), ".tmpdir");
        // killed between creating and tagging: empty, removed
        let untagged_empty = at(&format!(".nullspace-{dead_pid}-abd.tmp"));
        std::fs::write(&untagged_empty, "").unwrap();
        let untagged_dir = at(&format!(".nullspace-{dead_pid}-abe.tmpdir"));
        std::fs::create_dir(&untagged_dir).unwrap();
        // the user's files: named like temporaries but holding data, or with another inode
        let alive = at(&format!(".nullspace-{}-abc.tmp", std::process::id()));
        let user = at(".nullspace-notes.tmp");
        let named_alike = at(&format!(".nullspace-{dead_pid}-xyz.tmp"));
        let wrong_inode = at(&format!(".nullspace-{dead_pid}-xyz-i1.tmp"));
        let user_dir = at(&format!(".nullspace-{dead_pid}-xyz.tmpdir"));
        for f in [&alive, &user, &named_alike, &wrong_inode] {
            std::fs::write(f, "x").unwrap();
        }
        std::fs::create_dir(&user_dir).unwrap();
        std::fs::write(user_dir.join("notes"), "x").unwrap();
        // an input renamed as a tagged temporary is still never removed
        std::fs::write(at("in"), "x").unwrap();
        let input = rename_tagged(&at("in"), ".old");
        check_output(&at("out.txt"), &[&input]).unwrap();
        write_string_atomic(&at("out.txt"), "ok").unwrap();
        for gone in [&dead, &dead_dir, &untagged_empty, &untagged_dir] {
            assert!(!gone.exists(), "{gone:?} left");
        }
        for kept in [&alive, &user, &named_alike, &wrong_inode, &user_dir.join("notes"), &input] {
            assert!(kept.exists(), "{kept:?} removed");
        }
        assert_eq!(names(dir.path()).len(), 7, "{:?}", names(dir.path()));
    }

    #[test]
    fn directories_are_replaced_only_when_owned() {
        let root = tempfile::tempdir().unwrap();
        let d = root.path().join("b");
        let fill = |text: &'static str| {
            move |t: &Path| -> Result<()> {
                std::fs::write(t.join("m.json"), r#"{"format": "t"}"#).unwrap();
                std::fs::write(t.join("a.txt"), text).unwrap();
                Ok(())
            }
        };
        write_dir_atomic(&d, &FMT, fill("one")).unwrap();
        write_dir_atomic(&d, &FMT, fill("two")).unwrap();
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "two");
        assert_eq!(names(root.path()), vec!["b"], "no temporaries left");
        // A failing fill leaves the old directory and nothing else.
        assert!(write_dir_atomic(&d, &FMT, |_| Err(Error::Invalid("full".into()))).is_err());
        assert_eq!(std::fs::read_to_string(d.join("a.txt")).unwrap(), "two");
        assert_eq!(names(root.path()), vec!["b"]);
        // A foreign file: refused, nothing deleted.
        std::fs::write(d.join("mine.npz"), "user data").unwrap();
        let e = write_dir_atomic(&d, &FMT, fill("three")).unwrap_err().to_string();
        assert!(e.contains("mine.npz") && e.contains("not part of a test bundle"), "{e}");
        assert!(d.join("mine.npz").exists());
        // A directory whose marker the tool did not write.
        let u = root.path().join("u");
        std::fs::create_dir(&u).unwrap();
        std::fs::write(u.join("m.json"), "{}").unwrap();
        let e = check_output_dir(&u, &FMT, &[]).unwrap_err().to_string();
        assert!(e.contains("not a test bundle written by nullspace"), "{e}");
        assert_eq!(names(&u), vec!["m.json"]);
    }
}
