//! The continuous-time loop closed implicitly over each plant step, and the
//! exponential scheme: checks against properties the solution must have.

use fm_core::actuator::{ActuatorConfig, DeadZoneConfig, LogLevels, QuantizerConfig};
use fm_core::beam::Discretization;
use fm_core::control::{ControllerConfig, OpenLoopParams, PidParams, Torque};
use fm_core::disturbance::{DisturbanceConfig, Separable};
use fm_core::presets::{self, Method};
use fm_core::{simulate, FmResult, Scheme, SimConfig};

fn never() -> bool {
    false
}

fn rms_rel(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let num: f64 = a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>() / n as f64;
    let den = b.iter().fold(0.0_f64, |m, y| m.max(y.abs()));
    num.sqrt() / den
}

/// Closed implicitly, the torque of the step ending at t is the law at the
/// state at t: PID (ki = 0, ideal chain) gives tau(t) = -kp theta_n(t) -
/// kd theta_t(t) at every recorded instant, to rounding, for all three
/// schemes. Sampled, it would be the law one step earlier.
#[test]
fn pid_torque_is_the_law_at_the_end_of_its_step() -> FmResult<()> {
    // The explicit scheme on 16 finite-difference nodes, below its limit.
    let cases = [
        (Scheme::Implicit, Discretization::Hermite, 1e-3),
        (Scheme::Exponential, Discretization::Hermite, 1e-3),
        (Scheme::Explicit, Discretization::FiniteDifference, 1e-4),
    ];
    for (scheme, kind, dt) in cases {
        let mut c = SimConfig::paper(
            ControllerConfig::Pid(PidParams {
                kp: 20.0,
                ki: 0.0,
                kd: 5.0,
            }),
            ActuatorConfig::default(),
        );
        c.scheme = scheme;
        c.discretization = kind;
        c.dt = dt;
        c.t_end = 2.0;
        c.stride = 1;
        let out = simulate(&c, &never)?;
        let mut worst = 0.0_f64;
        for k in 0..out.t.len() {
            let law = -20.0 * (out.theta[k] - c.theta_d) - 5.0 * out.theta_dot[k];
            worst = worst.max((out.tau[k] - law).abs() / law.abs().max(1.0));
        }
        assert!(worst < 1e-12, "{scheme:?}: |tau - law| up to {worst:e}");
    }
    Ok(())
}

/// With a memoryless (logarithmic) quantizer and the dead zone, every step's
/// torque is a fixed point of tau = D(Q(u_d)): either the chain's output at
/// the recorded command, or, with the command on a band edge, a value
/// between the outputs on the two sides of that edge. Both kinds occur in the
/// proposed law's sliding phase.
#[test]
fn quantized_torque_is_a_fixed_point_of_the_chain() -> FmResult<()> {
    let chain = ActuatorConfig {
        quantizer: Some(QuantizerConfig::Logarithmic(LogLevels {
            u_min: 0.02,
            eps: 0.5,
        })),
        dead_zone: Some(DeadZoneConfig::SIMULATION),
        ..Default::default()
    };
    // The same chain, applied by hand (no memory, so no state to replay).
    let q = chain.quantizer.map(|q| q.build("q")).transpose()?;
    let d = fm_core::actuator::DeadZone::new(&DeadZoneConfig::SIMULATION, "d")?;
    let apply = |u: f64| {
        let mut q = q.clone().expect("a quantizer");
        d.apply(q.apply(u))
    };
    // The paper preset (exponential scheme, every step recorded) with the
    // memoryless quantizer, at 1 ms over 3 s.
    let mut c = presets::paper(Method::Proposed);
    (c.quantizer, c.dead_zone) = (chain.quantizer, chain.dead_zone);
    c.dt = 1e-3;
    c.t_end = 3.0;
    let out = simulate(&c, &never)?;
    let (mut flats, mut jumps) = (0, 0);
    for k in 1..out.t.len() {
        let (u, tau) = (out.u_d[k], out.tau[k]);
        // On a jump the solve stops on the torque (1e-9 of the outputs),
        // where the law is steep (|du_d/dtau| of 1e4-1e5): the recorded
        // command lies about 1e-5 off the threshold (1.2e-5 seen at 0.152 s),
        // relative. Adjacent thresholds are a factor 1 + delta = 1.33
        // apart, so this window still names one edge.
        let side = 1e-4 * u.abs();
        let (a, b) = (apply(u - side), apply(u + side));
        let (lo, hi) = (a.min(b), a.max(b));
        assert!(
            tau >= lo - 1e-12 && tau <= hi + 1e-12,
            "t = {}: tau = {tau} outside [{lo}, {hi}] at u_d = {u}",
            out.t[k]
        );
        if lo == hi {
            flats += 1;
        } else {
            jumps += 1;
        }
    }
    assert!(flats > 0 && jumps > 100, "flats {flats}, jumps {jumps}");
    Ok(())
}

/// The implicit loop converges to the same trajectory as the loop sampled
/// every step, which needs far smaller steps: the proposed law on the
/// paper's chain over 1 s, implicit at dt = 1e-4 against sampled at
/// dt = 2.5e-6 (their difference is dominated by the sampled run's own
/// O(dt) chattering error, about 0.3% of max |tip| at that step over 10 s).
#[test]
fn implicit_and_finely_sampled_loops_agree() -> FmResult<()> {
    let chain = ActuatorConfig {
        quantizer: Some(QuantizerConfig::Hysteresis(LogLevels {
            u_min: 0.02,
            eps: 0.5,
        })),
        dead_zone: Some(DeadZoneConfig::SIMULATION),
        ..Default::default()
    };
    let mut c = SimConfig::paper(ControllerConfig::paper_proposed(), chain);
    c.t_end = 1.0;
    c.store_profile = false;
    let mut fine = c.clone();
    fine.dt = 2.5e-6;
    fine.ts = Some(2.5e-6);
    fine.stride = 400;
    let mut coarse = c.clone();
    coarse.dt = 1e-4;
    coarse.stride = 10;
    let f = simulate(&fine, &never)?;
    let g = simulate(&coarse, &never)?;
    assert_eq!(f.t.len(), g.t.len());
    let e = rms_rel(&g.tip, &f.tip);
    assert!(e < 5e-3, "tip differs by {e:e} of max |tip|");
    let mut sampled = c.clone();
    sampled.dt = 1e-4;
    sampled.ts = Some(1e-4);
    sampled.stride = 10;
    // Sampled at the same coarse step the loop chatters at the step rate
    // (the boundary layer's gain times dt / I is far above 2): measured 8.6
    // times the implicit loop's difference.
    let s = simulate(&sampled, &never)?;
    let e_s = rms_rel(&s.tip, &f.tip);
    assert!(e_s > 4.0 * e, "sampled {e_s:e} vs implicit {e:e}");
    Ok(())
}

/// The exponential scheme has no time-step error for a held torque and a load
/// constant in time: a constant separable F and a constant open-loop torque
/// give the same states at dt = 10 ms, 5 ms and 1 ms, up to the accuracy of
/// the matrix exponentials (Pade with scaling and squaring; about 4e-10 of
/// max |tip| measured after 500 steps of 1 ms). A load varying in time is
/// taken at the mean of its end values, which converges at second order.
#[test]
fn exponential_scheme_is_exact_for_held_inputs() -> FmResult<()> {
    let n = 8;
    let mut c = SimConfig::paper(
        ControllerConfig::OpenLoop(OpenLoopParams {
            torque: Torque::Constant(0.05),
            dt: None,
        }),
        ActuatorConfig::default(),
    );
    c.n_nodes = n;
    c.initial = fm_core::sim::InitialConfig::paper();
    c.scheme = Scheme::Exponential;
    c.t_end = 0.5;
    let profile: Vec<f64> = (0..=n).map(|i| (i as f64 / n as f64).powi(2)).collect();
    c.disturbance = DisturbanceConfig::Separable(Separable {
        profile: profile.clone(),
        dt: 0.01,
        series: vec![0.3; 61],
    });
    let run = |c: &SimConfig, dt: f64| -> FmResult<fm_core::SimOutput> {
        let mut c = c.clone();
        c.dt = dt;
        c.stride = (0.01 / dt).round() as usize;
        simulate(&c, &never)
    };
    let a = run(&c, 0.01)?;
    let scale = a.tip.iter().fold(0.0_f64, |m, x| m.max(x.abs()));
    for dt in [0.005, 0.001] {
        let b = run(&c, dt)?;
        assert_eq!(a.t.len(), b.t.len());
        for k in 0..a.t.len() {
            assert!(
                (a.tip[k] - b.tip[k]).abs() <= 1e-8 * scale,
                "dt = {dt}, t = {}: tip {} vs {}",
                a.t[k],
                a.tip[k],
                b.tip[k]
            );
            assert!((a.theta[k] - b.theta[k]).abs() <= 1e-8 * a.theta[k].abs().max(1e-6));
        }
    }
    // F(z, t) = profile * sin(20 t): second order against dt = 1e-4.
    c.disturbance = DisturbanceConfig::Separable(Separable {
        profile,
        dt: 1e-4,
        series: (0..=5001).map(|k| (20.0 * k as f64 * 1e-4).sin()).collect(),
    });
    let fine = run(&c, 1e-4)?;
    let e1 = rms_rel(&run(&c, 0.01)?.tip, &fine.tip);
    let e2 = rms_rel(&run(&c, 0.005)?.tip, &fine.tip);
    let order = (e1 / e2).log2();
    assert!(
        (1.7..2.4).contains(&order),
        "order {order} ({e1:e}, {e2:e})"
    );
    Ok(())
}
