//! # fm_core
//!
//! The numerical core of flexquant: a single flexible link (Euler-Bernoulli
//! beam with tension and damping) on a rotating hub, driven through an actuator
//! chain (quantizer, dead zone) by a boundary controller.
//!
//! No Python lives here; `crates/fm_py` is the glue.

pub mod actuator;
pub mod batch;
mod cache;
pub mod control;
mod coupling;
pub mod error;

pub use error::{FmError, FmResult};
pub mod beam;
pub mod disturbance;
pub mod initial;
pub mod integrate;
pub mod lti;
pub mod metrics;
pub mod modes;
pub mod plant;
pub mod presets;
mod run_loop;
pub mod schema;
pub mod sensors;
pub mod signals;
pub mod sim;
pub mod sweep;
pub mod twolink;

pub use integrate::Scheme;
pub use metrics::{step_metrics, MetricSettings, StepMetrics};
pub use plant::Plant;
pub use signals::{Shape, Signal, SIGNALS};
pub use sim::{simulate, SimConfig, SimOutput, Simulation};
pub use sweep::{run_batch, SampleResult, SampleStatus, Trajectory};
