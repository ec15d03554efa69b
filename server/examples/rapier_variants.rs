//! Rapier's step on the UR5e under the integration parameters tried in issue 14 (item 3),
//! interleaved so the machine's drift hits every variant alike: 40 rounds of 2000 steps each,
//! median and best per step. `cargo run --release -p vguide-server --example rapier_variants`
use std::time::Instant;
use vguide_server::robot::{GRAVITY_M_PER_S2, JointArray, Kinematics, RobotModel, UR5E_HOME_Q};
use vguide_server::sim::Sim;

fn main() {
    let model = RobotModel::ur5e();
    let nofric = model.frictionless();
    let home: JointArray = UR5E_HOME_Q;
    let mut kin = Kinematics::default();
    model.forward(&home, &GRAVITY_M_PER_S2, &mut kin);
    let tau: JointArray = kin.gravity_torque.into();
    let dq: JointArray = [0.05, -0.02, 0.03, 0.01, 0.0, 0.02, 0.0];
    // vguide's parameters (no CCD, no stabilization pass) against those before issue 14's
    // item 3 (rapier's one CCD substep, one stabilization pass), with and without friction.
    let now = Sim::integration_parameters(1e-3);
    let mut before = now;
    before.max_ccd_substeps = 1;
    before.num_internal_stabilization_iterations = 1;
    let mut ccd_only = before;
    ccd_only.max_ccd_substeps = 0;
    let variants: Vec<(&str, &RobotModel, _)> = vec![
        ("before: CCD 1, stabilization 1", &model, before),
        ("CCD 0, stabilization 1", &model, ccd_only),
        ("now: CCD 0, stabilization 0", &model, now),
        ("before, no joint friction", &nofric, before),
        ("now, no joint friction", &nofric, now),
    ];
    let mut sims: Vec<Sim> = variants
        .iter()
        .map(|(_, m, p)| {
            let mut s = Sim::with_parameters(m, *p, GRAVITY_M_PER_S2);
            s.set_state(&home, &dq);
            s
        })
        .collect();
    let z = nalgebra::Vector3::zeros();
    let mut samples = vec![Vec::new(); sims.len()];
    for _rep in 0..40 {
        for (i, s) in sims.iter_mut().enumerate() {
            s.set_state(&home, &dq);
            let t0 = Instant::now();
            for _ in 0..2000 {
                s.step(&tau, z, z, z);
            }
            samples[i].push(t0.elapsed().as_secs_f64() / 2000.0 * 1e6);
        }
    }
    for (i, (name, _, _)) in variants.iter().enumerate() {
        let mut v = samples[i].clone();
        v.sort_by(f64::total_cmp);
        println!(
            "{name:32} median {:.2} µs  best {:.2} µs",
            v[v.len() / 2],
            v[0]
        );
    }
}
