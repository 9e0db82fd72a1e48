//! The Dataset file as `.npz` (docs/methods.md §2.4 / README "Dataset file"): `X` (N×P), `U` (N×Q), optional
//! `U_full`, `Pi` (N×Q), `N` (N×Q×Q), `Phi_A` (N×T×Q) as float64, and int64 labels
//! `constraint`, `pose`, `trajectory`, `step` (N). Files from elsewhere are read too: compressed
//! archives, Fortran order, either byte order, float32 and integer arrays, float labels that are
//! whole numbers.

use super::atomic::write_atomic;
use super::dataset::{label_from_float, Dataset, Labels};
use crate::error::{Error, Result};
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::{NpzReader, NpzWriter};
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

/// Opens an `.npz` archive and lists its arrays; a file that is no zip archive is an error that
/// says what it looks like instead (a MATLAB or HDF5 file, text).
pub(crate) fn open_npz(path: &Path) -> Result<(NpzReader<std::fs::File>, Vec<String>)> {
    super::input::check_npz(path)?;
    let f = super::input::open(path)?;
    let mut z = NpzReader::new(f).map_err(|e| {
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
        Error::parse(path, None, format!("not an .npz file: {e}{what}"))
    })?;
    let names = z.names().map_err(|e| Error::parse(path, None, e))?;
    Ok((z, names))
}

/// Reads one float array by name from an `.npz` file: its shape and row-major values
/// (float32 and integers converted to f64); an error naming the array when it is absent.
pub fn read_array(path: &Path, name: &str) -> Result<(Vec<usize>, Vec<f64>)> {
    let (mut z, names) = open_npz(path)?;
    read_float(&mut z, &names, name, path)?.ok_or_else(|| Error::parse(path, None, format!("no array '{name}'")))
}

/// The values of an `.npz` array in the widest type of its kind.
enum Numbers {
    Float(Vec<f64>),
    Int(Vec<i64>),
}

/// Reads array `name` as the first element type of the list that it holds, in row-major order
/// (Fortran-ordered arrays are transposed back); `None` if absent. numpy writes float64, but users
/// save float32 and integer arrays too.
fn read_numbers(
    z: &mut NpzReader<std::fs::File>,
    names: &[String],
    name: &str,
    path: &Path,
) -> Result<Option<(Vec<usize>, Numbers)>> {
    if !names.iter().any(|n| n == name) {
        return Ok(None);
    }
    macro_rules! try_as {
        ($t:ty, $kind:ident, $conv:expr) => {
            if let Ok(a) = z.by_name::<ndarray::OwnedRepr<$t>, IxDyn>(name) {
                let shape = a.shape().to_vec();
                let v = a.as_standard_layout().iter().map(|&x| $conv(x)).collect::<Option<Vec<_>>>();
                let v = v.ok_or_else(|| {
                    Error::parse(path, None, format!("array '{name}' holds integers beyond the 64-bit signed range"))
                })?;
                return Ok(Some((shape, Numbers::$kind(v))));
            }
        };
    }
    try_as!(f64, Float, Some);
    try_as!(f32, Float, |x| Some(f64::from(x)));
    try_as!(i64, Int, Some);
    try_as!(i32, Int, |x| Some(i64::from(x)));
    try_as!(i16, Int, |x| Some(i64::from(x)));
    try_as!(i8, Int, |x| Some(i64::from(x)));
    try_as!(u32, Int, |x| Some(i64::from(x)));
    try_as!(u16, Int, |x| Some(i64::from(x)));
    try_as!(u8, Int, |x| Some(i64::from(x)));
    try_as!(u64, Int, |x: u64| i64::try_from(x).ok());
    // Not a number type ndarray-npy reads (complex, bool, object, text) or not an .npy member at all.
    let e = z.by_name::<ndarray::OwnedRepr<f64>, IxDyn>(name).err().map(|e| e.to_string()).unwrap_or_default();
    let what = match e.split_once("descriptor (").and_then(|(_, r)| r.split_once(')')) {
        Some((d, _)) => format!("holds elements of type {d}: float64 expected (float32 and integers are converted)"),
        None => format!("is not a readable .npy array: {e}"),
    };
    Err(Error::parse(path, None, format!("array '{name}' {what}")))
}

/// Reads a float array by name as f64 (float32 and integers are converted), with its shape;
/// `None` if absent.
pub(crate) fn read_float(
    z: &mut NpzReader<std::fs::File>,
    names: &[String],
    name: &str,
    path: &Path,
) -> Result<Option<(Vec<usize>, Vec<f64>)>> {
    Ok(read_numbers(z, names, name, path)?.map(|(shape, v)| match v {
        Numbers::Float(v) => (shape, v),
        Numbers::Int(v) => (shape, v.into_iter().map(|x| x as f64).collect()),
    }))
}

/// Reads a label array of `n` entries: any integer type, or floats that are whole numbers (as
/// MATLAB and pandas often store them).
fn read_labels(
    z: &mut NpzReader<std::fs::File>,
    names: &[String],
    name: &str,
    n: usize,
    path: &Path,
) -> Result<Option<Vec<i64>>> {
    let v = match read_numbers(z, names, name, path)? {
        None => return Ok(None),
        Some((_, Numbers::Int(v))) => v,
        Some((_, Numbers::Float(v))) => {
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
fn read_task_points(
    z: &mut NpzReader<std::fs::File>,
    names: &[String],
    path: &Path,
) -> Result<Option<crate::data::TaskPoints>> {
    let cols = read_float(z, names, "task_point_columns", path)?;
    let origin = read_float(z, names, "task_point_origin", path)?;
    let axes = read_float(z, names, "task_point_axes", path)?;
    let bad = |m: String| Err(Error::parse(path, None, m));
    match (cols, origin, axes) {
        (None, None, None) => Ok(None),
        (Some((cs, c)), Some((os, o)), Some((as_, a))) => {
            if cs.len() != 1 || os != [3] || as_ != [c.len(), 3] {
                return bad(format!(
                    "task point arrays have shapes {cs:?}, {os:?}, {as_:?}; expected [K], [3], [K, 3]"
                ));
            }
            if let Some(v) = c.iter().find(|v| !(v.fract() == 0.0 && **v >= 0.0 && **v < 1e9)) {
                return bad(format!("task_point_columns holds {v}, not a column index"));
            }
            Ok(Some(crate::data::TaskPoints {
                columns: c.iter().map(|&v| v as usize).collect(),
                origin: [o[0], o[1], o[2]],
                axes: a.chunks_exact(3).map(|r| [r[0], r[1], r[2]]).collect(),
            }))
        }
        _ => bad("task_point_columns, task_point_origin and task_point_axes come together: some are missing".into()),
    }
}

/// Reads a Dataset `.npz`; only `X` and `U` are required.
pub fn read_npz(path: &Path) -> Result<Dataset> {
    let (mut z, names) = open_npz(path)?;
    // `Phi_b` (task features, N×R) is read on its own by the forced-action estimator.
    let known = [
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
    if let Some(u) = names.iter().find(|n| !known.contains(&n.as_str())) {
        return Err(Error::parse(path, None, format!("unknown array '{u}' (expected some of {})", known.join(", "))));
    }
    let (xs, x) =
        read_float(&mut z, &names, "X", path)?.ok_or_else(|| Error::parse(path, None, "missing required array 'X'"))?;
    let (us, u) =
        read_float(&mut z, &names, "U", path)?.ok_or_else(|| Error::parse(path, None, "missing required array 'U'"))?;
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
        match read_float(&mut z, &names, name, path)? {
            None => Ok(None),
            Some((s, v)) if s == want => Ok(Some(v)),
            Some((s, _)) => Err(Error::parse(path, None, format!("array '{name}' has shape {s:?}, expected {want:?}"))),
        }
    };
    let u_full = expect("U_full", &[n, q])?;
    let pi = expect("Pi", &[n, q])?;
    let nn = expect("N", &[n, q, q])?;
    let phi_a = match read_float(&mut z, &names, "Phi_A", path)? {
        None => None,
        Some((s, v)) if s.len() == 3 && s[0] == n && s[2] == q && s[1] > 0 => Some((s[1], v)),
        Some((s, _)) => {
            return Err(Error::parse(path, None, format!("array 'Phi_A' has shape {s:?}, expected [{n}, T, {q}]")))
        }
    };
    let task_points = read_task_points(&mut z, &names, path)?;
    let mut labels = Labels::single_group(n);
    if let Some(v) = read_labels(&mut z, &names, "constraint", n, path)? {
        labels.constraint = v;
    }
    if let Some(v) = read_labels(&mut z, &names, "pose", n, path)? {
        labels.pose = v;
    }
    if let Some(v) = read_labels(&mut z, &names, "trajectory", n, path)? {
        labels.trajectory = v;
    }
    if let Some(v) = read_labels(&mut z, &names, "step", n, path)? {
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
