//! The native half of the `rearrange` Python package: a loaded planner and a PLY reader,
//! with clouds crossing as raw little-endian buffers (the Python half, `rearrange/__init__.py`,
//! turns them into numpy arrays) and plans as JSON text.

use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use rearrange::plan::{PlanError, PlanOptions, Planner, PlannerConfig};
use rearrange::serve::InlineScene;
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A planner error as a Python exception: bad input is a `ValueError`, the rest `RuntimeError`.
fn py_error(e: PlanError) -> PyErr {
    match e {
        PlanError::Model(_) | PlanError::Sampler(_) | PlanError::TextGuidance(_) => PyRuntimeError::new_err(e.to_string()),
        _ => PyValueError::new_err(e.to_string()),
    }
}

/// The planner with its weights loaded once.
#[pyclass(frozen)]
struct NativePlanner {
    inner: Planner,
}

#[pymethods]
impl NativePlanner {
    /// Loads the weights: `model` (default: the shipped prior) and the default configuration
    /// with `samples` candidates per round.
    #[new]
    #[pyo3(signature = (model=None, samples=None))]
    fn new(py: Python<'_>, model: Option<PathBuf>, samples: Option<usize>) -> PyResult<NativePlanner> {
        let mut config = PlannerConfig::default();
        if let Some(m) = model {
            config.model = m;
        }
        if let Some(s) = samples {
            config.samples = s;
        }
        let inner = py.detach(|| Planner::load(&config)).map_err(py_error)?;
        Ok(NativePlanner { inner })
    }

    /// Plans `goal` on a cloud given as `points` (float32 x, y, z per point, little endian),
    /// `segments` (uint32 per point), `labels` (JSON object: segment id -> label), `env`
    /// (environment segment ids) and `camera`; `options` is a JSON object of `PlanOptions`.
    /// Returns the plan JSON.
    #[allow(clippy::too_many_arguments)]
    #[pyo3(signature = (points, segments, labels, env, camera, goal, options))]
    fn plan_buffers(&self, py: Python<'_>, points: &[u8], segments: &[u8], labels: &str, env: Vec<u32>, camera: Option<[f32; 3]>, goal: &str, options: &str) -> PyResult<String> {
        if points.len() % 12 != 0 || segments.len() % 4 != 0 {
            return Err(PyValueError::new_err("points must be (N, 3) float32 and segments (N,) uint32"));
        }
        let points: Vec<[f32; 3]> = points.chunks_exact(12).map(|c| [0, 4, 8].map(|k| f32::from_le_bytes([c[k], c[k + 1], c[k + 2], c[k + 3]]))).collect();
        let segments: Vec<u32> = segments.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        let labels: BTreeMap<String, String> = serde_json::from_str(labels).map_err(|e| PyValueError::new_err(format!("labels: {e}")))?;
        let options = parse_options(options)?;
        let scene = InlineScene { points, segments, labels, env, camera }.to_scene().map_err(|e| PyValueError::new_err(format!("scene: {e}")))?;
        self.plan_json(py, &scene, goal, &options, "arrays")
    }

    /// Plans `goal` on the scene PLY at `path`; `options` as for `plan_buffers`.
    fn plan_file(&self, py: Python<'_>, path: PathBuf, goal: &str, options: &str) -> PyResult<String> {
        let scene = rearrange::read_ply(&path).map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
        self.plan_json(py, &scene, goal, &parse_options(options)?, &path.display().to_string())
    }
}

impl NativePlanner {
    /// Plans with the GIL released; the plan JSON with its scene named `name`.
    fn plan_json(&self, py: Python<'_>, scene: &rearrange::Scene, goal: &str, options: &PlanOptions, name: &str) -> PyResult<String> {
        let plan = py.detach(|| self.inner.plan_with(scene, goal, options)).map_err(py_error)?;
        let mut output = plan.output;
        output.scene = name.to_string();
        serde_json::to_string(&output).map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }
}

/// `PlanOptions` from a JSON object.
fn parse_options(options: &str) -> PyResult<PlanOptions> {
    serde_json::from_str(options).map_err(|e| PyValueError::new_err(format!("options: {e}")))
}

/// Reads a scene PLY: (points float32 bytes, segments uint32 bytes, labels JSON, env ids,
/// camera or None).
#[pyfunction]
#[allow(clippy::type_complexity)]
fn read_ply_buffers(path: PathBuf) -> PyResult<(Vec<u8>, Vec<u8>, String, Vec<u32>, Option<[f32; 3]>)> {
    let scene = rearrange::read_ply(&path).map_err(|e| PyValueError::new_err(format!("{}: {e}", path.display())))?;
    let (mut points, mut segments) = (Vec::new(), Vec::new());
    let mut labels = BTreeMap::new();
    let mut env = Vec::new();
    for s in &scene.segments {
        for p in &s.points {
            for v in [p.x, p.y, p.z] {
                points.extend_from_slice(&v.to_le_bytes());
            }
            segments.extend_from_slice(&s.id.to_le_bytes());
        }
        if s.is_env {
            env.push(s.id);
        } else {
            labels.insert(s.id.to_string(), s.label.clone());
        }
    }
    let labels = serde_json::to_string(&labels).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
    Ok((points, segments, labels, env, scene.camera.map(|c| [c.x, c.y, c.z])))
}

#[pymodule]
fn _rearrange(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativePlanner>()?;
    m.add_function(wrap_pyfunction!(read_ply_buffers, m)?)?;
    Ok(())
}
