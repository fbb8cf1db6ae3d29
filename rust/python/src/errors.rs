//! The exceptions of `mpsflow._core`, made here from the core's [`MpsError`]: `MpsError` (the base),
//! `InvalidParameterError` (also a `ValueError`), `UnstableError` (also a `RuntimeError`) with its
//! typed `Cause`, and `CheckpointError` (raised by the Python package's checkpoint module).
//!
//! The exception classes are Python classes, defined in `exceptions.py` beside this file and run
//! once at module initialisation: the extension is built for CPython's limited API (abi3, one
//! wheel for 3.9 on), where PyO3 cannot subclass a built-in exception with a `#[pyclass]` before
//! 3.12. `Cause` (no built-in base) is a `#[pyclass]`. Each exception keeps its constructor's
//! arguments as `args`, so that pickling (`cls(*args)`) rebuilds it, and `str()` is its message.

use std::ffi::CString;

use mpsflow_core::MpsError;
use mpsflow_core::error::{Cause, Field};
use pyo3::exceptions::{PyAttributeError, PyTypeError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyFloat, PyInt, PyString, PyType};

/// The arguments of `Cause(kind, message, fields)`.
type CauseArgs<'py> = (String, String, Bound<'py, PyDict>);

/// A field's value of a [`UnstableCause`].
#[derive(Debug, Clone, PartialEq)]
enum Value {
    Int(i64),
    Float(f64),
    Str(String),
    None,
}

impl From<Field> for Value {
    fn from(f: Field) -> Self {
        match f {
            Field::Index(i) => Value::Int(i as i64),
            Field::Number(x) => Value::Float(x),
            Field::Name(s) => Value::Str(s.to_string()),
            Field::Unknown => Value::None,
        }
    }
}

impl Value {
    fn from_py(v: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(if v.is_none() {
            Value::None
        } else if let Ok(s) = v.cast::<PyString>() {
            Value::Str(s.to_string())
        } else if v.is_instance_of::<PyInt>() {
            Value::Int(v.extract()?)
        } else if v.is_instance_of::<PyFloat>() {
            Value::Float(v.extract()?)
        } else {
            return Err(PyTypeError::new_err(format!("a cause's field is an int, a float, a str or None, not {}", v.get_type().name()?)));
        })
    }

    fn to_py(&self, py: Python<'_>) -> Py<PyAny> {
        match self {
            Value::Int(i) => PyInt::new(py, *i).into_any().unbind(),
            Value::Float(x) => PyFloat::new(py, *x).into_any().unbind(),
            Value::Str(s) => PyString::new(py, s).into_any().unbind(),
            Value::None => py.None(),
        }
    }
}

/// Why a run went unstable: ``kind`` names the cause — ``"non_finite"`` (``quantity``),
/// ``"too_fast"`` (``speed``, ``limit`` [m/s]), ``"courant"`` (``courant``, ``limit``),
/// ``"through_wall"`` (``solid``), ``"out_of_domain"`` (``axis``, ``coordinate`` [m]) or
/// ``"solver"`` (``solver``: the solver's failure — ``"not_converged"`` (``iterations``,
/// ``tolerance``, ``relative_residual``, ``unknowns``, ``row``), ``"not_positive_definite"``
/// (``row``, ``unknowns``), ``"preconditioner_not_positive_definite"`` (``row``),
/// ``"non_finite_residual"`` (``row``, ``unknowns``), ``"coarse_analysis_failed"``
/// (``aggregates``), ``"coarse_not_positive_definite"`` (``aggregates``, ``aggregate``, ``row``) or
/// ``"two_level_needs_fused_kernel"``; a ``row`` is an unknown of the pressure equation, None where
/// not known). The fields are attributes (``cause.speed``) and the dict ``cause.fields``;
/// ``str(cause)`` is the message. Equal causes compare equal.
#[pyclass(frozen, module = "mpsflow._core", name = "Cause")]
#[derive(Debug, Clone, PartialEq)]
pub struct UnstableCause {
    kind: String,
    message: String,
    fields: Vec<(String, Value)>,
}

impl From<&Cause> for UnstableCause {
    fn from(c: &Cause) -> Self {
        UnstableCause {
            kind: c.kind().to_string(),
            message: c.to_string(),
            fields: c.fields().into_iter().map(|(name, v)| (name.to_string(), v.into())).collect(),
        }
    }
}

#[pymethods]
impl UnstableCause {
    #[new]
    #[pyo3(signature = (kind, message, fields = None), text_signature = "(kind, message, fields=None)")]
    fn new(kind: String, message: String, fields: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
        let fields = match fields {
            None => vec![],
            Some(d) => d.iter().map(|(k, v)| Ok((k.extract::<String>()?, Value::from_py(&v)?))).collect::<PyResult<_>>()?,
        };
        Ok(UnstableCause { kind, message, fields })
    }

    /// The cause's short name.
    #[getter]
    fn kind(&self) -> &str {
        &self.kind
    }

    /// The cause's fields by name (a new dict).
    #[getter]
    fn fields<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (name, v) in &self.fields {
            d.set_item(name, v.to_py(py))?;
        }
        Ok(d)
    }

    fn __getattr__(&self, py: Python<'_>, name: &str) -> PyResult<Py<PyAny>> {
        match self.fields.iter().find(|(n, _)| n == name) {
            Some((_, v)) => Ok(v.to_py(py)),
            None => Err(PyAttributeError::new_err(format!("a {:?} cause has no field {name:?}", self.kind))),
        }
    }

    /// ``(Cause, (kind, message, fields))``: pickles as its constructor's call.
    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyType>, CauseArgs<'py>)> {
        let me = slf.get();
        Ok((slf.get_type(), (me.kind.clone(), me.message.clone(), me.fields(slf.py())?)))
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        other.cast::<UnstableCause>().is_ok_and(|o| o.get() == self)
    }

    fn __hash__(&self) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        (&self.kind, &self.message).hash(&mut h);
        h.finish()
    }

    fn __str__(&self) -> &str {
        &self.message
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let mut s = format!("Cause({}", PyString::new(py, &self.kind).repr()?);
        for (name, v) in &self.fields {
            s += &format!(", {name}={}", v.to_py(py).bind(py).repr()?);
        }
        Ok(s + ")")
    }
}

/// The exception classes, made once.
struct Classes {
    mps_error: Py<PyType>,
    invalid_parameter: Py<PyType>,
    unstable: Py<PyType>,
    checkpoint: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

/// The source of the exception classes.
const EXCEPTIONS: &str = include_str!("exceptions.py");

fn classes(py: Python<'_>) -> PyResult<&'static Classes> {
    CLASSES.get_or_try_init(py, || {
        let namespace = PyDict::new(py);
        namespace.set_item("__name__", "mpsflow._core")?;
        let code = CString::new(EXCEPTIONS).expect("exceptions.py has no NUL byte");
        py.run(&code, Some(&namespace), None)?;
        let class = |name: &str| -> PyResult<Py<PyType>> {
            Ok(namespace.get_item(name)?.expect("exceptions.py defines the class").cast_into::<PyType>()?.unbind())
        };
        Ok(Classes {
            mps_error: class("MpsError")?,
            invalid_parameter: class("InvalidParameterError")?,
            unstable: class("UnstableError")?,
            checkpoint: class("CheckpointError")?,
        })
    })
}

/// Puts the exception classes into the module.
pub fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    let c = classes(py)?;
    m.add("MpsError", c.mps_error.bind(py))?;
    m.add("InvalidParameterError", c.invalid_parameter.bind(py))?;
    m.add("UnstableError", c.unstable.bind(py))?;
    m.add("CheckpointError", c.checkpoint.bind(py))
}

/// The exception of `e`: an `InvalidParameterError` or an `UnstableError` with its typed cause.
pub fn to_py(py: Python<'_>, e: MpsError) -> PyErr {
    let message = e.to_string();
    let made = classes(py).and_then(|c| match e {
        MpsError::InvalidParameter { name, value, allowed } => c.invalid_parameter.bind(py).call1((message, name, value, allowed)),
        MpsError::Unstable { step, time, particle, cause } => {
            let cause = Bound::new(py, UnstableCause::from(&cause))?;
            c.unstable.bind(py).call1((message, step, time, particle as i64, cause))
        }
    });
    match made {
        Ok(exc) => PyErr::from_value(exc),
        Err(err) => err,
    }
}
