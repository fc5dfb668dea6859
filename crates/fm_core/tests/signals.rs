//! The recorder: the byte budget checked against `max_output_bytes` is
//! exactly what a run pushes, and every column has the rows the signal
//! table gives it.

use fm_core::presets::{self, Method};
use fm_core::signals::{Layout, Shape, SIGNALS};
use fm_core::{FmError, FmResult, Simulation};

fn never() -> bool {
    false
}

#[test]
fn byte_budget_is_the_bytes_pushed() -> FmResult<()> {
    for store_profile in [false, true] {
        for energy_balance in [false, true] {
            // 25 steps (50 when sampled): a stride of 1, one that divides
            // them and one that does not.
            for (stride, ts) in [(1, None), (5, None), (7, None), (7, Some(2e-3))] {
                let mut c = presets::paper(Method::Pid);
                c.t_end = 0.05;
                c.stride = stride;
                if ts.is_some() {
                    c.dt = 1e-3;
                    c.ts = ts;
                }
                c.store_profile = store_profile;
                c.energy_balance = energy_balance;
                let case = format!(
                    "profile={store_profile} energy={energy_balance} stride={stride} ts={ts:?}"
                );
                let mut sim = Simulation::new(&c)?;
                let layout = sim.layout();
                let out = sim.run(&never)?;
                let columns = out.columns();
                let declared: usize = out.output_values.iter().map(|v| v.len() * 8).sum();
                let pushed = columns.iter().map(|(_, v)| v.len() * 8).sum::<usize>() + declared;
                // The PID records its integral.
                assert_eq!(layout.outputs, 1, "{case}");
                assert!(out.output_values.iter().all(|v| v.len() == layout.records));
                assert_eq!(pushed as u64, layout.bytes(), "{case}");
                assert_eq!(layout.records, out.t.len(), "{case}");
                for (s, v) in &columns {
                    assert_eq!(
                        v.len(),
                        layout.records * layout.width(s),
                        "{case}: {}",
                        s.name
                    );
                }
                let alpha = c.n_nodes + 1;
                // 12 scalars and the PID's integral, then the optional signals.
                let per_record =
                    13 + if store_profile { alpha } else { 0 } + if energy_balance { 3 } else { 0 };
                assert_eq!(layout.values_per_record(), per_record, "{case}");

                // The budget is the limit: at it the run is accepted, a byte below refused.
                c.max_output_bytes = layout.bytes();
                Simulation::new(&c)?;
                c.max_output_bytes = layout.bytes() - 1;
                match Simulation::new(&c) {
                    Err(FmError::OutputTooLarge {
                        bytes_needed,
                        bytes_limit,
                    }) => assert_eq!(
                        (bytes_needed, bytes_limit + 1),
                        (pushed as u64, pushed as u64)
                    ),
                    other => panic!("{case}: expected OutputTooLarge, got {other:?}"),
                }
            }
        }
    }
    Ok(())
}

#[test]
fn table_shapes_match_the_output() {
    let l = Layout::new(10, 1, 16, true, true);
    for s in SIGNALS {
        let want = match s.shape {
            Shape::Scalar | Shape::EnergyBalance => 1,
            Shape::Profile => 17,
        };
        assert_eq!(l.width(s), want, "{}", s.name);
    }
}
