//! Between numpy and the library: float arrays in (C or Fortran order, float64 or float32,
//! checked on entry), row-major `Vec<f64>` and numpy arrays out, library errors as Python
//! exceptions.

use numpy::{
    PyArrayDescrMethods, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A library error as a Python exception with the library's one-line message: `OSError` for a
/// file that cannot be read or written, `ValueError` for everything else (bad input).
pub fn to_py(e: nullspace::Error) -> PyErr {
    let msg = e.to_string().replace('\n', " ");
    match e {
        nullspace::Error::Io { .. } => PyOSError::new_err(msg),
        _ => PyValueError::new_err(msg),
    }
}

/// `Result` of the library to `PyResult`.
pub trait OrPy<T> {
    /// The value, or the error as a Python exception ([`to_py`]).
    fn or_py(self) -> PyResult<T>;
}

impl<T> OrPy<T> for nullspace::Result<T> {
    fn or_py(self) -> PyResult<T> {
        self.map_err(to_py)
    }
}

/// A `ValueError` with `msg`.
pub fn value_error(msg: impl Into<String>) -> PyErr {
    PyValueError::new_err(msg.into())
}

/// Float values read from a numpy array: borrowed in place when the array is C-ordered float64,
/// otherwise copied once into row-major order.
pub enum Floats<'py> {
    /// A C-contiguous float64 array, read in place.
    Borrowed(PyReadonlyArrayDyn<'py, f64>),
    /// Values converted from float32 and/or Fortran order, row-major.
    Owned(Vec<f64>),
}

impl Floats<'_> {
    /// The values in row-major order.
    pub fn as_slice(&self) -> &[f64] {
        match self {
            Floats::Borrowed(a) => a.as_slice().expect("checked C-contiguous"),
            Floats::Owned(v) => v,
        }
    }
    /// The values as an owned row-major vector.
    pub fn into_vec(self) -> Vec<f64> {
        match self {
            Floats::Borrowed(a) => a.as_slice().expect("checked C-contiguous").to_vec(),
            Floats::Owned(v) => v,
        }
    }
}

/// A float array argument: its shape and values. `name` is the argument's name in messages.
/// Accepted: numpy arrays of float64 or float32 in C or Fortran order; refused with a
/// `ValueError`: other objects, other dtypes, and strided (non-contiguous) views.
pub fn floats<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<(Vec<usize>, Floats<'py>)> {
    let arr = obj.cast::<PyUntypedArray>().map_err(|_| {
        let ty = obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "?".into());
        value_error(format!("{name} must be a numpy array of float64 or float32, got a {ty}"))
    })?;
    if !arr.is_aligned() {
        // a misaligned view (`np.frombuffer` at an odd offset) cannot be read in place: copied
        return floats(&obj.call_method0("copy")?, name);
    }
    let shape = arr.shape().to_vec();
    let (c, f) = (arr.is_c_contiguous(), arr.is_fortran_contiguous());
    if !c && !f {
        return Err(value_error(format!(
            "{name} is not contiguous (a strided view, shape {shape:?}): pass np.ascontiguousarray({name})"
        )));
    }
    let py = obj.py();
    let dtype = arr.dtype();
    if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) {
        let a = obj.cast::<PyArrayDyn<f64>>()?.try_readonly().map_err(|e| value_error(format!("{name}: {e}")))?;
        if c {
            return Ok((shape, Floats::Borrowed(a)));
        }
        return Ok((shape, Floats::Owned(a.as_array().iter().copied().collect())));
    }
    if dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
        let a = obj.cast::<PyArrayDyn<f32>>()?.try_readonly().map_err(|e| value_error(format!("{name}: {e}")))?;
        return Ok((shape, Floats::Owned(a.as_array().iter().map(|&v| v as f64).collect())));
    }
    Err(value_error(format!("{name} must hold float64 or float32 values, got dtype {dtype}")))
}

/// A 2-D float array `rows × cols`; `cols`, when given, is the required column count.
pub fn matrix<'py>(obj: &Bound<'py, PyAny>, name: &str, cols: Option<usize>) -> PyResult<(usize, usize, Floats<'py>)> {
    let (shape, v) = floats(obj, name)?;
    match (shape.as_slice(), cols) {
        (&[n, c], None) => Ok((n, c, v)),
        (&[n, c], Some(want)) if c == want => Ok((n, c, v)),
        (&[_, c], Some(want)) => {
            Err(value_error(format!("{name} has {c} columns but {want} are expected (shape {shape:?})")))
        }
        _ => Err(value_error(format!("{name} must be a 2-D array (N×columns), got shape {shape:?}"))),
    }
}

/// A 3-D float array `n × rows × cols` with `n` given, and `rows`/`cols` when given; returns
/// `(rows, cols, values)`.
pub fn stack(
    obj: &Bound<'_, PyAny>,
    name: &str,
    n: usize,
    rows: Option<usize>,
    cols: Option<usize>,
) -> PyResult<(usize, usize, Vec<f64>)> {
    let (shape, v) = floats(obj, name)?;
    let ok = |d: usize, want: Option<usize>| want.is_none_or(|w| w == d);
    match shape.as_slice() {
        &[m, r, c] if m == n && ok(r, rows) && ok(c, cols) => Ok((r, c, v.into_vec())),
        _ => Err(value_error(format!(
            "{name} has shape {shape:?} but [{n}, {}, {}] is expected",
            rows.map_or("T".into(), |r| r.to_string()),
            cols.map_or("Q".into(), |c| c.to_string())
        ))),
    }
}

/// Integer labels, one per sample: an integer array, or floats holding whole numbers.
pub fn labels(obj: &Bound<'_, PyAny>, name: &str, n: usize) -> PyResult<Vec<i64>> {
    let arr = obj
        .cast::<PyUntypedArray>()
        .map_err(|_| value_error(format!("{name} must be a numpy array of integer labels")))?;
    if !arr.is_aligned() || !arr.is_contiguous() {
        return labels(&obj.call_method0("copy")?, name, n);
    }
    let shape = arr.shape().to_vec();
    if shape != [n] {
        return Err(value_error(format!("{name} has shape {shape:?} but the data have {n} samples (shape [{n}])")));
    }
    let py = obj.py();
    let dtype = arr.dtype();
    if dtype.is_equiv_to(&numpy::dtype::<i64>(py)) {
        let a = obj.cast::<PyArrayDyn<i64>>()?.try_readonly().map_err(|e| value_error(format!("{name}: {e}")))?;
        return Ok(a.as_array().iter().copied().collect());
    }
    if dtype.is_equiv_to(&numpy::dtype::<i32>(py)) {
        let a = obj.cast::<PyArrayDyn<i32>>()?.try_readonly().map_err(|e| value_error(format!("{name}: {e}")))?;
        return Ok(a.as_array().iter().map(|&v| v as i64).collect());
    }
    if dtype.is_equiv_to(&numpy::dtype::<f64>(py)) || dtype.is_equiv_to(&numpy::dtype::<f32>(py)) {
        let (_, v) = floats(obj, name)?;
        return v
            .as_slice()
            .iter()
            .enumerate()
            .map(|(i, &x)| {
                if x.fract() == 0.0 && x.abs() < 9.0e15 {
                    Ok(x as i64)
                } else {
                    Err(value_error(format!("{name}[{i}] is {x}: labels must be whole numbers")))
                }
            })
            .collect();
    }
    Err(value_error(format!("{name} must hold integer labels, got dtype {dtype}")))
}

/// A row-major vector as a numpy array of `shape`.
pub fn array<'py>(py: Python<'py>, v: Vec<f64>, shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    Ok(numpy::PyArray1::from_vec(py, v).reshape(shape.to_vec())?.into_any())
}

/// Integer labels as a numpy `int64` array.
pub fn int_array<'py>(py: Python<'py>, v: Vec<i64>) -> Bound<'py, PyAny> {
    numpy::PyArray1::from_vec(py, v).into_any()
}

/// The names of a Dataset file's task-point map (all three or none): the state columns holding
/// the point's coordinates (K), the origin (3) and one axis per coordinate (K×3), base frame.
pub const TASK_POINT_KEYS: [&str; 3] = [
    nullspace::data::npz::DATASET_ARRAYS[11],
    nullspace::data::npz::DATASET_ARRAYS[12],
    nullspace::data::npz::DATASET_ARRAYS[13],
];

/// The task-point map held by `d` under [`TASK_POINT_KEYS`] (a dict or any mapping, e.g. a
/// loaded Dataset), checked against states of `p` columns; `None` when it holds none of them.
pub fn task_points(d: &Bound<'_, PyAny>, p: usize) -> PyResult<Option<nullspace::data::TaskPoints>> {
    let mut got = Vec::new();
    for k in TASK_POINT_KEYS {
        got.push(match d.get_item(k) {
            Ok(v) if !v.is_none() => Some(v),
            _ => None,
        });
    }
    let [Some(c), Some(o), Some(a)] = [&got[0], &got[1], &got[2]] else {
        if got.iter().any(Option::is_some) {
            return Err(value_error(format!("{} come together: some are missing", TASK_POINT_KEYS.join(", "))));
        }
        return Ok(None);
    };
    // as the file holds them (float64), or any numbers numpy takes (a list, integer columns)
    let np = d.py().import("numpy")?;
    let as_floats = |a: &Bound<'_, PyAny>, name: &str| -> PyResult<(Vec<usize>, Vec<f64>)> {
        let a = np.call_method1("asarray", (a, "float64")).map_err(|e| value_error(format!("{name}: {e}")))?;
        floats(&a, name).map(|(shape, v)| (shape, v.into_vec()))
    };
    let (cs, cols) = as_floats(c, "task_point_columns")?;
    let (os, origin) = as_floats(o, "task_point_origin")?;
    let (axs, axes) = as_floats(a, "task_point_axes")?;
    let t =
        nullspace::data::TaskPoints::from_arrays((&cs, &cols), (&os, &origin), (&axs, &axes)).map_err(value_error)?;
    t.check(p).or_py()?;
    Ok(Some(t))
}

/// A `Dataset` from a dict of arrays with the Dataset file's names (`X`, `U` required; `U_full`,
/// `Pi`, `N`, `Phi_A`, `constraint`, `pose`, `trajectory`, `step` and the task-point map's
/// [`TASK_POINT_KEYS`] optional).
pub fn dataset_from_dict(d: &Bound<'_, PyDict>) -> PyResult<nullspace::Dataset> {
    // every array of a Dataset file but the forced-action estimator's task features
    let known = || nullspace::data::npz::DATASET_ARRAYS.into_iter().filter(|&k| k != "Phi_b");
    for k in d.keys() {
        let k: String = k.extract().map_err(|_| value_error("dataset keys must be strings"))?;
        if !known().any(|n| n == k) {
            let names: Vec<&str> = known().collect();
            return Err(value_error(format!("unknown dataset array '{k}' (expected some of {})", names.join(", "))));
        }
    }
    let get = |k: &str| d.get_item(k);
    let x = get("X")?.ok_or_else(|| value_error("the dataset has no 'X' (states, N×P)"))?;
    let u = get("U")?.ok_or_else(|| value_error("the dataset has no 'U' (actions, N×Q)"))?;
    let opt = |k: &str| -> PyResult<Option<Bound<'_, PyAny>>> { Ok(get(k)?.filter(|v| !v.is_none())) };
    let (u_full, pi, n, phi_a) = (opt("U_full")?, opt("Pi")?, opt("N")?, opt("Phi_A")?);
    let mut data = dataset(&x, &u, u_full.as_ref(), pi.as_ref(), n.as_ref(), phi_a.as_ref(), "constraint", opt)?;
    data.task_points = task_points(d.as_any(), data.p)?;
    Ok(data)
}

/// A `Dataset` from its arrays; `label(name)` gives the label array `name` when there is one, and
/// `groups` is what the caller calls the constraint labels (in messages).
// One argument per array of the Dataset, as Python passes them.
#[allow(clippy::too_many_arguments)]
pub fn dataset<'py>(
    x: &Bound<'py, PyAny>,
    u: &Bound<'py, PyAny>,
    u_full: Option<&Bound<'py, PyAny>>,
    pi: Option<&Bound<'py, PyAny>>,
    n_true: Option<&Bound<'py, PyAny>>,
    phi_a: Option<&Bound<'py, PyAny>>,
    groups: &str,
    label: impl Fn(&str) -> PyResult<Option<Bound<'py, PyAny>>>,
) -> PyResult<nullspace::Dataset> {
    let (n, p, x) = matrix(x, "X", None)?;
    let (nu, q, u) = matrix(u, "U", None)?;
    if nu != n {
        return Err(value_error(format!("X has {n} rows but U has {nu}: one action per state is needed")));
    }
    let same = |a: Option<&Bound<'py, PyAny>>, name: &str| -> PyResult<Option<Vec<f64>>> {
        a.map(|a| {
            let (m, _, v) = matrix(a, name, Some(q))?;
            if m != n {
                return Err(value_error(format!("{name} has {m} rows but X has {n}")));
            }
            Ok(v.into_vec())
        })
        .transpose()
    };
    let u_full = same(u_full, "U_full")?;
    let pi = same(pi, "Pi")?;
    let n_true = n_true.map(|a| stack(a, "N", n, Some(q), Some(q)).map(|(_, _, v)| v)).transpose()?;
    let phi_a = phi_a.map(|a| stack(a, "Phi_A", n, None, Some(q)).map(|(t, _, v)| (t, v))).transpose()?;
    let mut labels = nullspace::data::Labels::single_group(n);
    for (name, slot) in [
        ("constraint", &mut labels.constraint),
        ("pose", &mut labels.pose),
        ("trajectory", &mut labels.trajectory),
        ("step", &mut labels.step),
    ] {
        if let Some(a) = label(name)? {
            *slot = self::labels(&a, if name == "constraint" { groups } else { name }, n)?;
        }
    }
    let d = nullspace::Dataset {
        p,
        q,
        x: x.into_vec(),
        u: u.into_vec(),
        u_full,
        pi,
        n: n_true,
        phi_a,
        labels,
        task_points: None,
    };
    d.validate().or_py()?;
    Ok(d)
}

/// A `Dataset` as a dict of numpy arrays with the Dataset file's names.
pub fn dataset_to_dict<'py>(py: Python<'py>, d: nullspace::Dataset) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let (n, p, q) = (d.len(), d.p, d.q);
    out.set_item("X", array(py, d.x, &[n, p])?)?;
    out.set_item("U", array(py, d.u, &[n, q])?)?;
    if let Some(v) = d.u_full {
        out.set_item("U_full", array(py, v, &[n, q])?)?;
    }
    if let Some(v) = d.pi {
        out.set_item("Pi", array(py, v, &[n, q])?)?;
    }
    if let Some(v) = d.n {
        out.set_item("N", array(py, v, &[n, q, q])?)?;
    }
    if let Some((t, v)) = d.phi_a {
        out.set_item("Phi_A", array(py, v, &[n, t, q])?)?;
    }
    if let Some(t) = d.task_points {
        let cols: Vec<f64> = t.columns.iter().map(|&c| c as f64).collect();
        out.set_item(TASK_POINT_KEYS[0], array(py, cols, &[t.columns.len()])?)?;
        out.set_item(TASK_POINT_KEYS[1], array(py, t.origin.to_vec(), &[3])?)?;
        out.set_item(TASK_POINT_KEYS[2], array(py, t.axes.concat(), &[t.axes.len(), 3])?)?;
    }
    let l = d.labels;
    out.set_item("constraint", int_array(py, l.constraint))?;
    out.set_item("pose", int_array(py, l.pose))?;
    out.set_item("trajectory", int_array(py, l.trajectory))?;
    out.set_item("step", int_array(py, l.step))?;
    Ok(out)
}
