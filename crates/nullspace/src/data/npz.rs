//! The Dataset file as `.npz` (docs/methods.md §2.4 / README "Dataset file"): `X` (N×P), `U` (N×Q), optional
//! `U_full`, `Pi` (N×Q), `N` (N×Q×Q), `Phi_A` (N×T×Q) as float64, and int64 labels
//! `constraint`, `pose`, `trajectory`, `step` (N). Files from elsewhere are read too: compressed
//! archives, Fortran order, either byte order, float32 and integer arrays, float labels that are
//! whole numbers.

use super::atomic::write_atomic;
use super::dataset::{label_from_float, Dataset, Labels};
use super::npy::Numbers;
use crate::error::{Error, Result};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzWriter;
use std::path::Path;

fn f64_array(shape: &[usize], v: &[f64]) -> ArrayD<f64> {
    ArrayD::from_shape_vec(IxDyn(shape), v.to_vec()).expect("shape checked by Dataset::validate")
}

/// Writes `d` to `path` as `.npz` (atomically).
pub fn write_npz(d: &Dataset, path: &Path) -> Result<()> {
    d.validate()?;
    let n = d.len();
    write_atomic(path, |w| {
        let mut z = NpzWriter::new(w);
        let e = |e: ndarray_npy::WriteNpzError| Error::io(path, e);
        z.add_array("X", &f64_array(&[n, d.p], &d.x)).map_err(e)?;
        z.add_array("U", &f64_array(&[n, d.q], &d.u)).map_err(e)?;
        if let Some(v) = &d.u_full {
            z.add_array("U_full", &f64_array(&[n, d.q], v)).map_err(e)?;
        }
        if let Some(v) = &d.pi {
            z.add_array("Pi", &f64_array(&[n, d.q], v)).map_err(e)?;
        }
        if let Some(v) = &d.n {
            z.add_array("N", &f64_array(&[n, d.q, d.q], v)).map_err(e)?;
        }
        if let Some((t, v)) = &d.phi_a {
            z.add_array("Phi_A", &f64_array(&[n, *t, d.q], v)).map_err(e)?;
        }
        if let Some(t) = &d.task_points {
            let cols: Vec<f64> = t.columns.iter().map(|&c| c as f64).collect();
            z.add_array("task_point_columns", &f64_array(&[cols.len()], &cols)).map_err(e)?;
            z.add_array("task_point_origin", &f64_array(&[3], &t.origin)).map_err(e)?;
            z.add_array("task_point_axes", &f64_array(&[t.axes.len(), 3], &t.axes.concat())).map_err(e)?;
        }
        for (name, l) in [
            ("constraint", &d.labels.constraint),
            ("pose", &d.labels.pose),
            ("trajectory", &d.labels.trajectory),
            ("step", &d.labels.step),
        ] {
            z.add_array(name, &ndarray::Array1::from(l.clone())).map_err(e)?;
        }
        z.finish().map_err(e)?;
        Ok(())
    })
}

/// Writes named float64 arrays (`(name, shape, row-major values)`) to an `.npz` file,
/// atomically; e.g. predictions `Pi_hat` (N×Q).
pub fn write_arrays(path: &Path, arrays: &[(&str, Vec<usize>, &[f64])]) -> Result<()> {
    for (name, shape, v) in arrays {
        if shape.iter().product::<usize>() != v.len() {
            return Err(Error::Shape(format!("array '{name}' of shape {shape:?} cannot hold {} values", v.len())));
        }
    }
    write_atomic(path, |w| {
        let mut z = NpzWriter::new(w);
        let e = |e: ndarray_npy::WriteNpzError| Error::io(path, e);
        for (name, shape, v) in arrays {
            z.add_array(*name, &f64_array(shape, v)).map_err(e)?;
        }
        z.finish().map_err(e)?;
        Ok(())
    })
}

/// An open `.npz` archive: its members are read one at a time, each through a bounded
/// inflater that stops at the size the archive's directory declares (a deflate stream holding
/// more is refused, never inflated), and decoded by the one `.npy` reader ([`super::npy`]).
pub(crate) struct Archive {
    zip: zip::ZipArchive<std::fs::File>,
    names: Vec<String>,
    path: std::path::PathBuf,
}

/// The array name of a member (`X.npy` → `X`).
fn array_name(member: &str) -> &str {
    member.strip_suffix(".npy").unwrap_or(member)
}

/// The names of every entry of a zip's central directory, duplicates included (the zip reader
/// keeps one entry per name, so two members named `X.npy` would otherwise pass as one).
fn central_names(f: &mut std::fs::File, start: u64, path: &Path) -> Result<Vec<String>> {
    use std::io::{Read, Seek, SeekFrom};
    let mut dir = Vec::new();
    f.seek(SeekFrom::Start(start)).map_err(|e| Error::io(path, e))?;
    f.read_to_end(&mut dir).map_err(|e| Error::io(path, e))?;
    let mut names = Vec::new();
    let mut at = 0usize;
    while dir.get(at..at + 4) == Some(b"PK\x01\x02") && dir.len() >= at + 46 {
        let u16_at = |k: usize| usize::from(u16::from_le_bytes([dir[at + k], dir[at + k + 1]]));
        let (n, e, c) = (u16_at(28), u16_at(30), u16_at(32));
        let Some(name) = dir.get(at + 46..at + 46 + n) else { break };
        names.push(String::from_utf8_lossy(name).into_owned());
        at += 46 + n + e + c;
    }
    Ok(names)
}

/// Opens an `.npz` archive and checks it before any array is read: the decompressed size of
/// all members against the limits (docs/robustness.md), no member name twice, and every `.npy`
/// member's header and declared shape against the bytes it holds. A file that is no zip archive
/// is an error that says what it looks like instead (a MATLAB or HDF5 file, text).
pub(crate) fn open_npz(path: &Path) -> Result<Archive> {
    let mut f = super::input::open(path)?;
    let size = f.metadata().map_err(|e| Error::io(path, e))?.len();
    let mut zip = zip::ZipArchive::new(f.try_clone().map_err(|e| Error::io(path, e))?).map_err(|e| {
        let head = super::input::read_head(path, 512);
        let what = if head.starts_with(b"MATLAB") {
            " (it is a MATLAB .mat file: save the arrays with numpy.savez, e.g. after scipy.io.loadmat)"
        } else if head.starts_with(b"\x89HDF") {
            " (it is an HDF5 file, e.g. MATLAB -v7.3: save the arrays with numpy.savez)"
        } else if !head.is_empty() && std::str::from_utf8(&head).is_ok() {
            " (it is text: a CSV file? `learn` reads CSV; the other commands read Dataset .npz)"
        } else {
            ""
        };
        Error::parse(path, None, format!("not an .npz file: {}{what}", super::input::one_line(&e.to_string())))
    })?;
    let all = central_names(&mut f, zip.central_directory_start(), path)?;
    let mut seen = std::collections::HashSet::new();
    if let Some(twice) = all.iter().find(|n| !seen.insert(array_name(n))) {
        return Err(Error::parse(path, None, format!("the archive holds two members named '{}'", clip(twice))));
    }
    let mut total: u64 = 0;
    for i in 0..zip.len() {
        let m = zip.by_index_raw(i).map_err(|e| zip_error(path, &e))?;
        total = total.saturating_add(m.size());
    }
    super::input::check_inflation(path, size, total)?;
    let names: Vec<String> = zip.file_names().map(|n| array_name(n).to_string()).collect();
    let mut archive = Archive { zip, names, path: path.to_path_buf() };
    for i in 0..archive.names.len() {
        archive.check_header(i)?;
    }
    Ok(archive)
}

/// An error about array `name`: "array 'X' holds …" about its data, "array 'X': the .npy
/// header …" about its header.
fn array_error(path: &Path, name: &str, e: String) -> Error {
    let sep = if ["holds", "declares", "is "].iter().any(|w| e.starts_with(w)) { " " } else { ": " };
    Error::parse(path, None, format!("array '{}'{sep}{e}", clip(name)))
}

fn zip_error(path: &Path, e: &zip::result::ZipError) -> Error {
    Error::parse(path, None, format!("not a readable .npz archive: {}", super::input::one_line(&e.to_string())))
}

impl Archive {
    /// The array names (member names without `.npy`).
    pub(crate) fn names(&self) -> &[String] {
        &self.names
    }

    /// Checks the header of member `i` (if it is an `.npy` member) against its declared size,
    /// reading only the header.
    fn check_header(&mut self, i: usize) -> Result<()> {
        use std::io::Read;
        let path = self.path.clone();
        let name = self.names[i].clone();
        let err = |e: String| array_error(&path, &name, e);
        let mut m = self.zip.by_index(i).map_err(|e| zip_error(&path, &e))?;
        let declared = m.size();
        let mut head = Vec::new();
        (&mut m).take(12).read_to_end(&mut head).map_err(|e| err(e.to_string()))?;
        let Some(want) = super::npy::header_len(&head) else {
            return Ok(()); // not an .npy member: the reader says so when it is asked for
        };
        if want > declared || want > 1 << 20 {
            return Err(err("the .npy header is truncated".into()));
        }
        (&mut m).take(want - head.len() as u64).read_to_end(&mut head).map_err(|e| err(e.to_string()))?;
        super::npy::check_member(&head, declared).map_err(err)
    }

    /// The bytes of member `name`, inflated no further than its declared size; `None` if absent.
    fn member(&mut self, name: &str) -> Result<Option<Vec<u8>>> {
        use std::io::Read;
        let Some(i) = self.zip.index_for_name(&format!("{name}.npy")).or_else(|| self.zip.index_for_name(name)) else {
            return Ok(None);
        };
        let path = self.path.clone();
        let err = |e: String| array_error(&path, name, e);
        let mut m = self.zip.by_index(i).map_err(|e| zip_error(&path, &e))?;
        let declared = m.size();
        let mut bytes = Vec::with_capacity(usize::try_from(declared).unwrap_or(0));
        (&mut m).take(declared.saturating_add(1)).read_to_end(&mut bytes).map_err(|e| err(e.to_string()))?;
        if bytes.len() as u64 > declared {
            return Err(err(format!(
                "the member inflates past the {declared} bytes the archive's directory declares: the file is corrupt"
            )));
        }
        if (bytes.len() as u64) < declared {
            return Err(err(format!(
                "the member holds {} of its {declared} bytes: the file is truncated",
                bytes.len()
            )));
        }
        Ok(Some(bytes))
    }

    /// Array `name` decoded: its shape and row-major values; `None` if absent.
    fn numbers(&mut self, name: &str) -> Result<Option<(Vec<usize>, Numbers)>> {
        let Some(bytes) = self.member(name)? else { return Ok(None) };
        let decoded = if super::npy::header_len(&bytes).is_none() {
            Err("is not an .npy array (no \\x93NUMPY magic)".to_string())
        } else {
            super::npy::decode(&bytes)
        };
        decoded.map(Some).map_err(|e| array_error(&self.path, name, e))
    }

    /// Reads a float array by name as f64 (float32 and integers are converted), with its
    /// shape; `None` if absent.
    pub(crate) fn float(&mut self, name: &str) -> Result<Option<(Vec<usize>, Vec<f64>)>> {
        Ok(self.numbers(name)?.map(|(shape, v)| match v {
            Numbers::Float(v) => (shape, v),
            Numbers::Int(v) => (shape, v.into_iter().map(|x| x as f64).collect()),
        }))
    }
}

fn clip(s: &str) -> String {
    super::csv::clip(s)
}

/// Reads one float array by name from an `.npz` file: its shape and row-major values
/// (float32 and integers converted to f64); an error naming the array when it is absent.
pub fn read_array(path: &Path, name: &str) -> Result<(Vec<usize>, Vec<f64>)> {
    open_npz(path)?.float(name)?.ok_or_else(|| Error::parse(path, None, format!("no array '{name}'")))
}

/// Reads a label array of `n` entries: any integer type, or floats that are whole numbers (as
/// MATLAB and pandas often store them); 1-D only.
fn read_labels(z: &mut Archive, name: &str, n: usize, path: &Path) -> Result<Option<Vec<i64>>> {
    let Some((shape, numbers)) = z.numbers(name)? else { return Ok(None) };
    if shape.len() != 1 {
        return Err(Error::parse(path, None, format!("label '{name}' has shape {shape:?}, expected [{n}] (1-D)")));
    }
    let v = match numbers {
        Numbers::Int(v) => v,
        Numbers::Float(v) => {
            if let Some(k) = v.iter().position(|&x| label_from_float(x).is_none()) {
                return Err(Error::parse(path, None, format!("label '{name}' entry {k} is {}, not an integer", v[k])));
            }
            v.into_iter().filter_map(label_from_float).collect()
        }
    };
    if v.len() != n {
        return Err(Error::parse(path, None, format!("label '{name}' has {} entries but X has {n} rows", v.len())));
    }
    Ok(Some(v))
}

/// The task-point map (`task_point_columns` (K), `task_point_origin` (3), `task_point_axes`
/// (K×3)), when the file has it: all three members or none.
fn read_task_points(z: &mut Archive, path: &Path) -> Result<Option<crate::data::TaskPoints>> {
    let cols = z.float("task_point_columns")?;
    let origin = z.float("task_point_origin")?;
    let axes = z.float("task_point_axes")?;
    let bad = |m: String| Err(Error::parse(path, None, m));
    match (cols, origin, axes) {
        (None, None, None) => Ok(None),
        (Some((cs, c)), Some((os, o)), Some((as_, a))) => {
            match crate::data::TaskPoints::from_arrays((&cs, &c), (&os, &o), (&as_, &a)) {
                Ok(t) => Ok(Some(t)),
                Err(m) => bad(m),
            }
        }
        _ => bad("task_point_columns, task_point_origin and task_point_axes come together: some are missing".into()),
    }
}

/// The arrays a Dataset file may hold (`X` and `U` required): per sample, then the task-point
/// map ([`TaskPoints::from_arrays`](crate::data::TaskPoints::from_arrays)). `Phi_b` (task
/// features, N×R) is read on its own by the forced-action estimator.
pub const DATASET_ARRAYS: [&str; 14] = [
    "X",
    "U",
    "U_full",
    "Pi",
    "N",
    "Phi_A",
    "Phi_b",
    "constraint",
    "pose",
    "trajectory",
    "step",
    "task_point_columns",
    "task_point_origin",
    "task_point_axes",
];

/// Reads a Dataset `.npz`; only `X` and `U` are required.
pub fn read_npz(path: &Path) -> Result<Dataset> {
    let mut z = open_npz(path)?;
    let names = z.names().to_vec();
    let known = DATASET_ARRAYS;
    if let Some(u) = names.iter().find(|n| !known.contains(&n.as_str())) {
        return Err(Error::parse(path, None, format!("unknown array '{u}' (expected some of {})", known.join(", "))));
    }
    let (xs, x) = z.float("X")?.ok_or_else(|| Error::parse(path, None, "missing required array 'X'"))?;
    let (us, u) = z.float("U")?.ok_or_else(|| Error::parse(path, None, "missing required array 'U'"))?;
    if xs.len() != 2 || us.len() != 2 {
        return Err(Error::parse(path, None, format!("X and U must be 2-D, got shapes {xs:?} and {us:?}")));
    }
    let (n, p, q) = (xs[0], xs[1], us[1]);
    if us[0] != n {
        return Err(Error::parse(path, None, format!("X has {n} rows but U has {}", us[0])));
    }
    if n == 0 {
        return Err(Error::parse(path, None, "the file holds no samples"));
    }
    let mut expect = |name: &str, want: &[usize]| -> Result<Option<Vec<f64>>> {
        match z.float(name)? {
            None => Ok(None),
            Some((s, v)) if s == want => Ok(Some(v)),
            Some((s, _)) => Err(Error::parse(path, None, format!("array '{name}' has shape {s:?}, expected {want:?}"))),
        }
    };
    let u_full = expect("U_full", &[n, q])?;
    let pi = expect("Pi", &[n, q])?;
    let nn = expect("N", &[n, q, q])?;
    let phi_a = match z.float("Phi_A")? {
        None => None,
        Some((s, v)) if s.len() == 3 && s[0] == n && s[2] == q && s[1] > 0 => Some((s[1], v)),
        Some((s, _)) => {
            return Err(Error::parse(path, None, format!("array 'Phi_A' has shape {s:?}, expected [{n}, T, {q}]")))
        }
    };
    let task_points = read_task_points(&mut z, path)?;
    let mut labels = Labels::single_group(n);
    if let Some(v) = read_labels(&mut z, "constraint", n, path)? {
        labels.constraint = v;
    }
    if let Some(v) = read_labels(&mut z, "pose", n, path)? {
        labels.pose = v;
    }
    if let Some(v) = read_labels(&mut z, "trajectory", n, path)? {
        labels.trajectory = v;
    }
    if let Some(v) = read_labels(&mut z, "step", n, path)? {
        labels.step = v;
    }
    let d = Dataset { p, q, x, u, u_full, pi, n: nn, phi_a, labels, task_points };
    d.validate().map_err(|e| Error::parse(path, None, e))?;
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact() {
        let mut d = Dataset::from_states_actions(2, 2, vec![0.1, 1., 2., 3.], vec![1., 0., 0., 1.]).unwrap();
        d.pi = Some(vec![1., 2., 3., 4.]);
        d.n = Some(vec![1., 0., 0., 1., 0.5, 0.5, 0.5, 0.5]);
        d.phi_a = Some((1, vec![0., 1., 1., 0.]));
        d.labels.constraint = vec![4, 7];
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.npz");
        write_npz(&d, &p).unwrap();
        let r = read_npz(&p).unwrap();
        assert_eq!(r, d);
    }

    #[test]
    fn garbage_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.npz");
        std::fs::write(&p, b"not a zip").unwrap();
        assert!(read_npz(&p).is_err());
        assert!(read_npz(&dir.path().join("missing.npz")).is_err());
    }
}
