//! The `fork` task done by the virtual trainee (docs/trainee.md "The fork", docs/blending.md
//! "The fork"): a person with the trainee's imperfections demonstrates branch A, branch B and
//! A again into an empty library on the simulated arm (manual clock) — two new guides and a
//! merge — then runs to each bin under `probabilistic` blending of the library, tick by tick,
//! and to each bin with guide A only. Printed: the table of docs/blending.md and the README.

use vguide_shared::protocol::ClusterDecision;
use vguide_tests::TestServer;
use vguide_tests::trainee::TraineeConfig;
use vguide_tests::trainee::fork::{ForkConfig, fork_table, run_fork};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_trainee_learns_two_bins_into_a_library_and_follows_it() -> anyhow::Result<()> {
    let srv = TestServer::spawn().await?;
    let api = srv.api();
    let fork = ForkConfig::default();
    // Another person: FORK_SEED=N.
    let seed = std::env::var("FORK_SEED").map_or(1, |v| v.parse().unwrap());
    let cfg = TraineeConfig::with_seed(seed);
    let o = run_fork(&api, &cfg, fork).await?;
    let decisions = o.clusters.clone().map(|c| c.decision);
    let reasons = o.clusters.clone().map(|c| c.reason);
    assert_eq!(
        decisions,
        [
            ClusterDecision::NewGuide,
            ClusterDecision::NewGuide,
            ClusterDecision::Merged
        ],
        "{reasons:?}"
    );
    // The third demonstration refined A.
    assert_eq!(o.version_a, 2);
    eprintln!("FORK learning: {}", reasons.join(" / "));
    eprintln!("FORK table ({}):", fork_table(&o, fork));
    for (name, r) in [("A", &o.library[0]), ("B", &o.library[1])] {
        let past = r.past_fork_m.expect("the intended guide took over");
        // Issue 16's goal: within 3 cm of the fork.
        assert!(
            past <= 0.03,
            "bin {name}: the intended guide took over {past} m past the fork"
        );
        assert!(
            r.end_error_m < 0.01,
            "bin {name}: {} m from the end of its guide",
            r.end_error_m
        );
        // The person's guides disagree in orientation at the fork, which moves each VM along s
        // (docs/blending.md "The fork"): up to 3 N per tick there, against < 1 N with
        // demonstrations that agree (the guide_sets test) and ≤ 2 N at a switch (blend_tests).
        assert!(
            r.peak_step_n <= 5.0,
            "bin {name}: force step {} N",
            r.peak_step_n
        );
    }
    // With guide A alone the operator cannot reach bin B, and works harder trying.
    let [_, one_b] = o.one_guide;
    assert!(one_b.end_error_m > 0.05, "{}", one_b.end_error_m);
    assert!(one_b.effort_n_s > o.library[1].effort_n_s);
    srv.stop().await?;
    Ok(())
}
