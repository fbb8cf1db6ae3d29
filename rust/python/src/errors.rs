//! The exceptions of `mpsflow._core`, made here from the core's [`MpsError`]: `MpsError` (the base),
//! `InvalidParameterError` (also a `ValueError`), `UnstableError` (also a `RuntimeError`) with its
//! typed `Cause`, and `CheckpointError` (raised by the Python package's checkpoint module).
//!
//! PyO3 classes have one base, so the two classes with a second, built-in base are made at module
//! initialisation as Python subclasses of both: `InvalidParameterError(_InvalidParameter, ValueError)`,
//! where `_InvalidParameter` (a subclass of `MpsError`) holds the fields. Each exception keeps its
//! constructor's arguments as `args`, so that pickling (`cls(*args)`) rebuilds it, and `str()` is
//! its message.

use mpsflow_core::MpsError;
use mpsflow_core::error::{Cause, Field};
use pyo3::exceptions::{PyAttributeError, PyException, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyFloat, PyInt, PyString, PyTuple, PyType};

/// Base class of every error mpsflow raises on purpose.
#[pyclass(extends = PyException, subclass, frozen, module = "mpsflow._core", name = "MpsError")]
pub struct PyMpsError;

#[pymethods]
impl PyMpsError {
    #[new]
    #[pyo3(signature = (*_args, **_kwargs), text_signature = "(*args)")]
    fn new(_args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> Self {
        PyMpsError
    }
}

/// The fields of `InvalidParameterError` (which is also a `ValueError`).
#[pyclass(extends = PyMpsError, subclass, frozen, module = "mpsflow._core", name = "_InvalidParameter")]
pub struct InvalidParameterFields {
    message: Py<PyAny>,
    /// The parameter.
    #[pyo3(get)]
    name: Py<PyAny>,
    /// The value given.
    #[pyo3(get)]
    value: Py<PyAny>,
    /// What is allowed.
    #[pyo3(get)]
    allowed: Py<PyAny>,
}

#[pymethods]
impl InvalidParameterFields {
    #[new]
    #[pyo3(signature = (message, name = None, value = None, allowed = None), text_signature = "(message, name='', value='', allowed='')")]
    fn new(
        py: Python<'_>,
        message: Py<PyAny>,
        name: Option<Py<PyAny>>,
        value: Option<Py<PyAny>>,
        allowed: Option<Py<PyAny>>,
    ) -> PyClassInitializer<Self> {
        let or_empty = |v: Option<Py<PyAny>>| v.unwrap_or_else(|| PyString::new(py, "").into_any().unbind());
        PyClassInitializer::from(PyMpsError).add_subclass(InvalidParameterFields {
            message,
            name: or_empty(name),
            value: or_empty(value),
            allowed: or_empty(allowed),
        })
    }

    /// `args`: the constructor's arguments, all four (keywords too).
    #[pyo3(signature = (*_args, **_kwargs))]
    fn __init__(slf: &Bound<'_, Self>, _args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        let me = slf.get();
        let py = slf.py();
        slf.setattr("args", (me.message.clone_ref(py), me.name.clone_ref(py), me.value.clone_ref(py), me.allowed.clone_ref(py)))
    }

    fn __str__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(self.message.bind(py).str()?.to_string())
    }
}

/// The fields of `UnstableError` (which is also a `RuntimeError`).
#[pyclass(extends = PyMpsError, subclass, frozen, module = "mpsflow._core", name = "_Unstable")]
pub struct UnstableFields {
    message: Py<PyAny>,
    /// The step that failed (the simulation is still at ``step - 1``).
    #[pyo3(get)]
    step: u64,
    /// The time that step would have reached [s].
    #[pyo3(get)]
    time: f64,
    /// Index of the particle the failure is about.
    #[pyo3(get)]
    particle: i64,
    /// What went wrong: a :class:`Cause`.
    #[pyo3(get)]
    cause: Py<PyAny>,
}

#[pymethods]
impl UnstableFields {
    #[new]
    #[pyo3(
        signature = (message, step = 0, time = 0.0, particle = -1, cause = None),
        text_signature = "(message, step=0, time=0.0, particle=-1, cause='')"
    )]
    fn new(py: Python<'_>, message: Py<PyAny>, step: u64, time: f64, particle: i64, cause: Option<Py<PyAny>>) -> PyClassInitializer<Self> {
        let cause = cause.unwrap_or_else(|| PyString::new(py, "").into_any().unbind());
        PyClassInitializer::from(PyMpsError).add_subclass(UnstableFields { message, step, time, particle, cause })
    }

    /// `args`: the constructor's arguments, all five (keywords too).
    #[pyo3(signature = (*_args, **_kwargs))]
    fn __init__(slf: &Bound<'_, Self>, _args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        let me = slf.get();
        let py = slf.py();
        slf.setattr("args", (me.message.clone_ref(py), me.step, me.time, me.particle, me.cause.clone_ref(py)))
    }

    /// The cause's short name (``cause.kind``; None if the cause has none).
    #[getter]
    fn kind(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        let cause = self.cause.bind(py);
        Ok(if cause.hasattr("kind")? { Some(cause.getattr("kind")?.unbind()) } else { None })
    }

    fn __str__(&self, py: Python<'_>) -> PyResult<String> {
        Ok(self.message.bind(py).str()?.to_string())
    }
}

/// A checkpoint file cannot be written or read back: missing, truncated, corrupted (its SHA-256
/// checksum does not match), of another format version, or not a checkpoint at all.
///
/// Attributes
/// ----------
/// path : str
///     The file.
/// reason : str
///     What is wrong with it.
#[pyclass(extends = PyMpsError, subclass, frozen, module = "mpsflow._core", name = "CheckpointError")]
pub struct CheckpointError {
    message: String,
    /// The file.
    #[pyo3(get)]
    path: String,
    /// What is wrong with it.
    #[pyo3(get)]
    reason: String,
}

#[pymethods]
impl CheckpointError {
    #[new]
    fn new(path: &Bound<'_, PyAny>, reason: String) -> PyResult<PyClassInitializer<Self>> {
        let path = path.str()?;
        let message = format!("checkpoint {}: {reason}", path.repr()?);
        Ok(PyClassInitializer::from(PyMpsError).add_subclass(CheckpointError { message, path: path.to_string(), reason }))
    }

    /// `args`: ``(path, reason)``.
    #[pyo3(signature = (*_args, **_kwargs))]
    fn __init__(slf: &Bound<'_, Self>, _args: &Bound<'_, PyTuple>, _kwargs: Option<&Bound<'_, PyDict>>) -> PyResult<()> {
        let me = slf.get();
        slf.setattr("args", (me.path.as_str(), me.reason.as_str()))
    }

    fn __str__(&self) -> &str {
        &self.message
    }
}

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

/// The two classes with two bases, made once.
struct Classes {
    invalid_parameter: Py<PyType>,
    unstable: Py<PyType>,
}

static CLASSES: PyOnceLock<Classes> = PyOnceLock::new();

/// `type(name, bases, {...})` in module `mpsflow._core`.
fn class_with_bases<'py>(py: Python<'py>, name: &str, doc: &str, bases: Bound<'py, PyTuple>) -> PyResult<Py<PyType>> {
    let namespace = PyDict::new(py);
    namespace.set_item("__module__", "mpsflow._core")?;
    namespace.set_item("__qualname__", name)?;
    namespace.set_item("__doc__", doc)?;
    Ok(py.get_type::<PyType>().call1((name, bases, namespace))?.cast_into::<PyType>()?.unbind())
}

const INVALID_PARAMETER_DOC: &str = "A parameter or input is outside what is allowed (also a ValueError).

``InvalidParameterError(message, name='', value='', allowed='')``.

Attributes
----------
name, value, allowed : str
    The parameter, the value given, and what is allowed.
";

const UNSTABLE_DOC: &str = "A run went unstable (also a RuntimeError). The simulation keeps the state from before the failing step.

``UnstableError(message, step=0, time=0.0, particle=-1, cause='')``.

Attributes
----------
step : int
    The step that failed (the simulation is still at ``step - 1``).
time : float
    The time that step would have reached [s].
particle : int
    Index of the particle the failure is about (for a failed pressure solve: the particle of the
    unknown the solver names, else of the first unknown).
cause : Cause
    What went wrong, a typed value: ``cause.kind`` is one of ``'non_finite'``, ``'too_fast'``,
    ``'courant'``, ``'through_wall'``, ``'out_of_domain'``, ``'solver'``; the variant's fields are
    attributes (``cause.speed``, ``cause.limit``, ``cause.solver``, ...) and ``cause.fields``;
    ``str(cause)`` is the message (see :class:`mpsflow._core.Cause`).
kind : str
    ``cause.kind``.
";

fn classes(py: Python<'_>) -> PyResult<&'static Classes> {
    CLASSES.get_or_try_init(py, || {
        let invalid_bases = PyTuple::new(py, [py.get_type::<InvalidParameterFields>(), py.get_type::<PyValueError>()])?;
        let unstable_bases = PyTuple::new(py, [py.get_type::<UnstableFields>(), py.get_type::<PyRuntimeError>()])?;
        Ok(Classes {
            invalid_parameter: class_with_bases(py, "InvalidParameterError", INVALID_PARAMETER_DOC, invalid_bases)?,
            unstable: class_with_bases(py, "UnstableError", UNSTABLE_DOC, unstable_bases)?,
        })
    })
}

/// Puts the exception classes into the module.
pub fn add_to(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let c = classes(m.py())?;
    m.add("InvalidParameterError", c.invalid_parameter.bind(m.py()))?;
    m.add("UnstableError", c.unstable.bind(m.py()))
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
