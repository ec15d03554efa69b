//! Criterion: the cost of following several guides (docs/blending.md) on the default arm —
//! the whole tick with 1, 4 and 8 guides blended `probabilistic`, and the blend alone
//! (every guide's VM, Eq. 4 and Eq. 9, the weights and the tank).

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Translation3, Vector6};
use std::hint::black_box;
use std::sync::Arc;
use vguide_server::control::{ActiveGuide, GuideSet, OperatorAction};
use vguide_server::robot::{GRAVITY_M_PER_S2, Kinematics, RobotModel, UR5E_HOME_Q};
use vguide_server::rt::{Command, ManualClock, SessionCore, SessionShared, Worker};
use vguide_server::scenario::home_arc_guide;
use vguide_shared::XSpline;
use vguide_shared::protocol::{BlendMode, BlendParams, Gains, GuideRef, MAX_GUIDES, Mode};

/// `n` copies of the home arc, 1 cm apart sideways: the tool is near all of them, so every
/// guide has weight and runs Eq. (9) (the costly case).
fn guides(model: &RobotModel, n: usize) -> [Option<Arc<ActiveGuide>>; MAX_GUIDES] {
    let base = home_arc_guide(model, &UR5E_HOME_Q);
    let mut out = [const { None }; MAX_GUIDES];
    for (k, slot) in out.iter_mut().enumerate().take(n) {
        let mut spec = base.clone();
        for kp in &mut spec.key_points {
            kp.position[1] += 0.01 * k as f64 - 0.005 * (n - 1) as f64;
        }
        *slot = Some(Arc::new(ActiveGuide {
            guide: GuideRef {
                id: k as i64 + 1,
                version: 1,
            },
            spline: XSpline::new(&spec).unwrap(),
        }));
    }
    out
}

fn params() -> BlendParams {
    BlendParams {
        blend: BlendMode::Probabilistic,
        sigma_m: 0.02,
        ..BlendParams::default()
    }
}

fn bench(c: &mut Criterion) {
    let model = Arc::new(RobotModel::ur5e());
    for n in [1, 4, 8] {
        let shared = SessionShared::new();
        let mut worker = Worker::new(ManualClock::default(), 1);
        worker.push(Box::new(SessionCore::new(
            model.clone(),
            Gains::default(),
            UR5E_HOME_Q,
            shared.clone(),
        )));
        shared
            .send(Command::SetGuides {
                guides: guides(&model, n),
                params: params(),
            })
            .unwrap();
        shared.send(Command::SetMode(Mode::Guided)).unwrap();
        shared
            .send(Command::SetOperator(OperatorAction::Wrench(Vector6::new(
                2.0, 1.0, 0.0, 0.0, 0.0, 0.0,
            ))))
            .unwrap();
        for _ in 0..300 {
            worker.run_period();
        }
        c.bench_function(&format!("guide_set/tick/{n}"), |b| {
            b.iter(|| worker.run_period())
        });

        let mut kin = Kinematics::default();
        model.forward(&UR5E_HOME_Q, &GRAVITY_M_PER_S2, &mut kin);
        let mut set = GuideSet::new(Gains::default());
        set.set_mode(Mode::Guided);
        set.set_guides(
            guides(&model, n),
            params(),
            &kin.world_from_tcp,
            &mut |_| {},
        );
        let twist = Vector6::new(0.01, 0.02, 0.0, 0.0, 0.0, 0.0);
        let mut k = 0u64;
        c.bench_function(&format!("guide_set/blend/{n}"), |b| {
            b.iter(|| {
                // The tool creeps along: warm projections, moving VMs.
                k += 1;
                let dx = 1e-5 * (k % 1000) as f64;
                let tool = Translation3::new(dx, 0.0, 0.0) * kin.world_from_tcp;
                black_box(set.update(black_box(&tool), &twist, 1e-3).unwrap())
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
