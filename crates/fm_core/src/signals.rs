//! The recorded signals: the plant's fixed table ([`SIGNALS`]), from which
//! the output struct ([`SimOutput`]), the record of one instant, the
//! reservation, the push and the byte budget are all generated, and the
//! outputs a run's components declare when they are built ([`Output`]: a
//! law's states and u_a, the sensors' readings), recorded in
//! [`SimOutput::outputs`] beside them. The Python layer reads the fixed
//! table (`_core.signals()`) to build its result type and takes the
//! declared part from each run.
//!
//! Adding a plant signal is one line in the `signal_table!` invocation below
//! plus the line of the run loop that computes its value (the record is a
//! struct literal there, so a missing value does not compile). A component
//! adds its own by declaring them ([`crate::control::Controller::outputs`]).

use serde::Serialize;

use crate::beam::Beam;
use crate::error::{FmError, FmResult};

/// The unit of the signals in the chain's command unit: the run's
/// [`SimOutput::command_unit`] ("N m" for a torque drive, "V" for a motor).
pub const COMMAND_UNIT: &str = "command";

/// How a signal is stored per recorded instant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    /// One value per instant.
    Scalar,
    /// The nodal values z_0..z_N per instant (a row of N+1 values), only
    /// with `store_profile`.
    Profile,
    /// One value per instant, only with `energy_balance`.
    EnergyBalance,
}

/// One recorded signal.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Signal {
    /// Field name in [`SimOutput`] and in the Python result.
    pub name: &'static str,
    pub unit: &'static str,
    /// One line: what the signal is.
    pub doc: &'static str,
    pub shape: Shape,
}

/// A signal a component declares when it is built (a law's state, its u_a,
/// a sensor's reading): one value per recorded instant, the value at the
/// last control instant (of a state, the value the command was computed
/// from, before the state advanced).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Output {
    /// Its name in the result (unique among the run's signals).
    pub name: String,
    pub unit: String,
    /// One line: what the signal is.
    pub doc: String,
}

impl Output {
    pub fn new(name: impl Into<String>, unit: impl Into<String>, doc: impl Into<String>) -> Self {
        Output {
            name: name.into(),
            unit: unit.into(),
            doc: doc.into(),
        }
    }
}

/// What a run records: how many instants, and which optional signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layout {
    /// Recorded instants: every `stride` steps from step 0, and the last step.
    pub records: usize,
    /// Nodes of the grid, N + 1 (the width of a profile row).
    pub nodes: usize,
    pub store_profile: bool,
    pub energy_balance: bool,
    /// The declared outputs recorded ([`Output`]), one value each per instant.
    pub outputs: usize,
}

impl Layout {
    /// The layout of a run of `n_steps` plant steps recorded every `stride`
    /// (>= 1) steps and at the last one, on `n_intervals` grid intervals.
    pub fn new(
        n_steps: usize,
        stride: usize,
        n_intervals: usize,
        store_profile: bool,
        energy_balance: bool,
    ) -> Self {
        let stride = stride.max(1);
        Layout {
            records: n_steps / stride + 1 + usize::from(n_steps % stride != 0),
            nodes: n_intervals.saturating_add(1),
            store_profile,
            energy_balance,
            outputs: 0,
        }
    }

    /// Values of `s` recorded per instant.
    pub fn width(&self, s: &Signal) -> usize {
        self.width_of(s.shape)
    }

    fn width_of(&self, shape: Shape) -> usize {
        match shape {
            Shape::Scalar => 1,
            Shape::Profile if self.store_profile => self.nodes,
            Shape::EnergyBalance if self.energy_balance => 1,
            Shape::Profile | Shape::EnergyBalance => 0,
        }
    }

    /// Elements of a column's vector for the whole run.
    fn elements(&self, shape: Shape) -> usize {
        self.records.saturating_mul(self.width_of(shape))
    }

    /// Values recorded per instant, over every signal of [`SIGNALS`] and
    /// the declared outputs.
    pub fn values_per_record(&self) -> usize {
        SIGNALS.iter().map(|s| self.width(s)).sum::<usize>() + self.outputs
    }

    /// Bytes of the recorded signals of the whole run (saturating).
    pub fn bytes(&self) -> u64 {
        (self.records as u64)
            .saturating_mul(self.values_per_record() as u64)
            .saturating_mul(std::mem::size_of::<f64>() as u64)
    }
}

/// Names a declared output cannot take: the run's own fields beside its
/// signals (of [`SimOutput`], and of the result the Python layer builds
/// from it: the grid `z`, `kappa`, the scenario, the status, the declared
/// list itself).
pub const RESERVED: &[&str] = &[
    // The result's attributes and methods, and the keys its files add.
    "units",
    "signals",
    "all_signals",
    "series",
    "metrics",
    "plot",
    "animate",
    "save",
    "to_pandas",
    "to_xarray",
    "run_attrs",
    "title",
    "source",
    "scenario_toml",
    "n_steps",
    "n_updates",
    "n_switches",
    "dt",
    "ts",
    "n_nodes",
    "command_unit",
    "outputs",
    "declared",
    "z",
    "kappa",
    "scenario",
    "success",
    "message",
];

/// The outputs a run records: each component's declared outputs, in order
/// (`from` names the component, as the scenario does: "controller",
/// "sensors"). A name that is a plant signal's or another output's is
/// refused naming the component: the result could not hold both.
pub fn declared(from: &[(&str, Vec<Output>)]) -> FmResult<Vec<Output>> {
    let refuse = |path: &str, name: &str, what: String| {
        FmError::invalid(
            path,
            format!("(records {name})"),
            format!("records an output named `{name}`, which is {what}; rename it"),
        )
    };
    let mut out: Vec<(&str, Output)> = Vec::new();
    for (path, outputs) in from {
        for o in outputs {
            if SIGNALS.iter().any(|s| s.name == o.name) {
                return Err(refuse(
                    path,
                    &o.name,
                    "the name of a signal of the plant".into(),
                ));
            }
            if RESERVED.contains(&o.name.as_str()) {
                return Err(refuse(
                    path,
                    &o.name,
                    "the name of a field of the run's result".into(),
                ));
            }
            if let Some((first, _)) = out.iter().find(|(_, p)| p.name == o.name) {
                // Blamed on the component that declared it first (the
                // controller, whose states the user names), not on the
                // one whose names are fixed.
                let what = if first == path {
                    "declared twice".to_string()
                } else {
                    format!("recorded by the {path} too")
                };
                return Err(refuse(first, &o.name, what));
            }
            out.push((path, o.clone()));
        }
    }
    Ok(out.into_iter().map(|(_, o)| o).collect())
}

macro_rules! signal_table {
    ($(
        $name:ident: $shape:ident, $unit:literal, $doc:literal;
    )*) => {
        /// Every recorded signal, in recording order.
        pub const SIGNALS: &[Signal] = &[$(
            Signal {
                name: stringify!($name),
                unit: $unit,
                doc: $doc,
                shape: Shape::$shape,
            },
        )*];

        /// Recorded signals (one entry per recorded instant; see [`SIGNALS`]
        /// for the units and shapes) and the run's counts.
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct SimOutput {
            $(
                #[doc = concat!($doc, " \\[", $unit, "\\]")]
                pub $name: Vec<f64>,
            )*
            /// The declared outputs ([`Output`]), in the order of
            /// [`SimOutput::output_values`].
            pub outputs: Vec<Output>,
            /// One column per declared output, a value per instant.
            pub output_values: Vec<Vec<f64>>,
            pub n_steps: usize,
            pub n_updates: usize,
            /// Number of control updates at which the quantizer output changed.
            pub n_switches: usize,
            pub dt: f64,
            pub ts: f64,
            pub n_nodes: usize,
            /// Unit of the commands u_d and v (and their means): the drive's
            /// input unit, "N m" or "V".
            pub command_unit: &'static str,
        }

        /// The values of one recorded instant (a profile as the state's unknowns).
        pub(crate) struct Record<'a> {
            $( pub $name: signal_table!(@value 'a, $shape), )*
            /// The declared outputs' values, one per output.
            pub outputs: &'a [f64],
        }

        impl SimOutput {
            /// Reserves every column for the whole run; an allocation that
            /// fails (or whose size overflows) is an error, not an abort.
            /// On error no column holds any memory.
            pub(crate) fn try_reserve(
                &mut self,
                layout: &Layout,
            ) -> Result<(), std::collections::TryReserveError> {
                let reserved = (|| -> Result<(), std::collections::TryReserveError> {
                    $( self.$name.try_reserve_exact(layout.elements(Shape::$shape))?; )*
                    self.output_values.try_reserve_exact(layout.outputs)?;
                    for _ in 0..layout.outputs {
                        let mut column = Vec::new();
                        column.try_reserve_exact(layout.records)?;
                        self.output_values.push(column);
                    }
                    Ok(())
                })();
                if reserved.is_err() {
                    $( self.$name = Default::default(); )*
                    self.output_values = Vec::new();
                }
                reserved
            }

            /// Appends one instant: [`Layout::width`] values of every signal.
            pub(crate) fn push(&mut self, r: &Record<'_>, beam: &Beam, layout: &Layout) {
                $( signal_table!(@push $shape, layout, beam, self.$name, r.$name); )*
                for (column, x) in self.output_values.iter_mut().zip(r.outputs) {
                    column.push(*x);
                }
            }

            /// The values of the declared output named `name`, if the run
            /// has one.
            pub fn output(&self, name: &str) -> Option<&[f64]> {
                let i = self.outputs.iter().position(|o| o.name == name)?;
                self.output_values.get(i).map(Vec::as_slice)
            }

            /// Every signal of [`SIGNALS`] with its values (rows flattened).
            pub fn columns(&self) -> Vec<(&'static Signal, &[f64])> {
                let mut signals = SIGNALS.iter();
                let mut out = Vec::with_capacity(SIGNALS.len());
                $(
                    if let Some(s) = signals.next() {
                        out.push((s, &self.$name[..]));
                    }
                )*
                out
            }

            /// Like [`SimOutput::columns`], taking the values (no copy).
            pub fn into_columns(self) -> Vec<(&'static Signal, Vec<f64>)> {
                let mut signals = SIGNALS.iter();
                let mut out = Vec::with_capacity(SIGNALS.len());
                $(
                    if let Some(s) = signals.next() {
                        out.push((s, self.$name));
                    }
                )*
                out
            }
        }
    };
    (@value $lt:lifetime, Profile) => { &$lt [f64] };
    (@value $lt:lifetime, $shape:ident) => { f64 };
    (@push Profile, $layout:ident, $beam:ident, $col:expr, $v:expr) => {
        if $layout.store_profile {
            $beam.push_profile($v, &mut $col);
        }
    };
    (@push EnergyBalance, $layout:ident, $beam:ident, $col:expr, $v:expr) => {
        if $layout.energy_balance {
            $col.push($v);
        }
    };
    (@push $shape:ident, $layout:ident, $beam:ident, $col:expr, $v:expr) => {
        $col.push($v)
    };
}

signal_table! {
    t: Scalar, "s", "Time of the recorded instant";
    theta: Scalar, "rad", "Hub angle theta";
    theta_dot: Scalar, "rad/s", "Hub rate theta_t";
    tip: Scalar, "m", "Tip deflection alpha(L, t)";
    energy: Scalar, "J", "Total mechanical energy E(t) of the discrete model";
    tau: Scalar, "N m", "Hub torque applied: the drive's torque for D(v)";
    u_d: Scalar, "command", "Command at the chain's input (the law's output times command_gain)";
    v: Scalar, "command", "Command as the chain's stages before the dead zone leave it (Q(sat(u_d)) in the paper's order, sat(Q(u_d)) on the rig)";
    theta_n: Scalar, "rad", "Tracking error theta - theta_d";
    u_d_mean: Scalar, "command",
        "Mean of u_d over the plant steps of the recording interval ending at t (u_d itself at t = 0)";
    v_mean: Scalar, "command",
        "Mean of v over the plant steps of the recording interval ending at t (v itself at t = 0)";
    tau_mean: Scalar, "N m",
        "Mean of tau over the plant steps of the recording interval ending at t (tau itself at t = 0)";
    alpha: Profile, "m",
        "Deflection profile alpha(z_i, t) at the nodes z_0..z_N (no values when store_profile is off)";
    work_tau: EnergyBalance, "J",
        "Cumulative work of the torque, Int theta_t tau dt (only with energy_balance)";
    work_damping: EnergyBalance, "J",
        "Cumulative dissipation, Int c Int kappa_t^2 dz dt (only with energy_balance)";
    work_disturbance: EnergyBalance, "J",
        "Cumulative work of the disturbance, Int Int kappa_t F dz dt (only with energy_balance)";
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_unique() {
        for (i, s) in SIGNALS.iter().enumerate() {
            assert!(SIGNALS[..i].iter().all(|o| o.name != s.name), "{}", s.name);
        }
        let out = SimOutput::default();
        let names: Vec<&str> = out.columns().iter().map(|(s, _)| s.name).collect();
        let table: Vec<&str> = SIGNALS.iter().map(|s| s.name).collect();
        assert_eq!(names, table);
    }

    #[test]
    fn records_are_every_stride_and_the_last_step() {
        for (n_steps, stride, want) in [(0, 1, 1), (10, 1, 11), (10, 5, 3), (11, 5, 4), (4, 10, 2)]
        {
            let l = Layout::new(n_steps, stride, 8, true, false);
            let by_loop = (0..=n_steps)
                .filter(|k| k % stride == 0 || *k == n_steps)
                .count();
            assert_eq!((l.records, by_loop), (want, want), "{n_steps} / {stride}");
        }
    }
}
