//! The `Storage` trait against both backends (docs/architecture.md §9), below the API:
//! concurrent appenders (8 and 32, on one pool and on two, as two instances would be), session
//! summaries, instance rows, and — on Postgres — version notifications across pools and the store
//! going down and coming back (`Unavailable`).

use std::f64::consts::FRAC_PI_2;
use std::sync::Arc;
use vguide_server::storage::{
    self, InstanceRow, NewVersion, SessionRow, Storage, StorageError, VersionEvent, now_unix_ms,
    token_sha256,
};
use vguide_shared::protocol::{Change, ClockKind, Gains, Mode};
use vguide_shared::{GuideSpec, KeyPoint, Parameterization};
use vguide_tests::{Backend, backend_tests, fresh_database, pg};

fn spec(n: usize, dy: f64) -> GuideSpec {
    GuideSpec {
        key_points: (0..n)
            .map(|i| KeyPoint {
                position: [0.4 + 0.05 * i as f64, 0.1 + dy, 0.3],
                orientation: [0.0, 1.0, 0.0, 0.0],
            })
            .collect(),
        lever_arm_m: 0.1,
        parameterization: Parameterization::ArcLength,
    }
}

fn version(dy: f64) -> NewVersion {
    NewVersion {
        spec: spec(4, dy),
        s_max: 0.15,
        change: Change::KeyPointMoved { index: 1 },
        programming_time_s: None,
    }
}

fn created() -> NewVersion {
    NewVersion {
        change: Change::Created {
            source: vguide_shared::protocol::GuideSource::Api,
        },
        ..version(0.0)
    }
}

backend_tests!(
    concurrent_appenders_on_one_pool,
    concurrent_appenders_on_two_pools,
    instances_round_trip,
    session_summaries,
    versions_round_trip,
);

/// Instance rows (docs/cluster.md): upsert replaces, list is ordered by id, delete forgets.
async fn instances_round_trip(backend: Backend) -> anyhow::Result<()> {
    let db = fresh_database(backend).await?;
    let store = storage::open(&db.url).await?;
    assert!(store.list_instances().await?.is_empty());
    let now = now_unix_ms();
    let mut b = InstanceRow {
        id: "b".into(),
        url: "http://127.0.0.1:8082".into(),
        sessions: 3,
        lease_until_unix_ms: now + 5000,
        updated_at_unix_ms: now,
    };
    let a = InstanceRow {
        id: "a".into(),
        url: "http://127.0.0.1:8081".into(),
        sessions: 0,
        ..b.clone()
    };
    store.upsert_instance(&b).await?;
    store.upsert_instance(&a).await?;
    assert_eq!(store.list_instances().await?, vec![a.clone(), b.clone()]);
    b.sessions = 64;
    b.url = "http://10.0.0.2:8080".into();
    b.lease_until_unix_ms += 1000;
    store.upsert_instance(&b).await?;
    assert_eq!(store.list_instances().await?, vec![a.clone(), b.clone()]);
    store.delete_instance("a").await?;
    assert_eq!(store.list_instances().await?, vec![b]);
    // SQLite has no cross-instance notifications; Postgres has (tested below).
    assert_eq!(
        store.version_events().is_some(),
        backend == Backend::Postgres
    );
    store.close().await?;
    Ok(())
}

/// The next version event, within 10 s.
async fn next(events: &mut tokio::sync::mpsc::Receiver<VersionEvent>) -> Option<VersionEvent> {
    tokio::time::timeout(std::time::Duration::from_secs(10), events.recv())
        .await
        .ok()
        .flatten()
}

/// Postgres `LISTEN/NOTIFY` (docs/cluster.md): a version appended through one pool reaches a
/// listener on another pool as `Committed { id, version }`, once committed; a conflict (nothing
/// committed) sends nothing; after the server restarts the listener says `Resync`.
#[tokio::test]
async fn postgres_version_events_reach_other_instances() -> anyhow::Result<()> {
    let cluster = tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS)).await??;
    let url = cluster.create_database()?;
    let writer = storage::open(&url).await?;
    let listener = storage::open(&url).await?;
    let mut events = listener.version_events().expect("postgres notifies");
    let id = writer.create_guide("watched", created()).await?.id;
    // The LISTEN is issued by a background task: give it a moment.
    tokio::time::sleep(std::time::Duration::from_millis(500)).await;
    writer.append_version(id, 1, version(0.01)).await?;
    assert_eq!(
        next(&mut events).await,
        Some(VersionEvent::Committed { id, version: 2 })
    );
    assert!(matches!(
        writer.append_version(id, 1, version(0.02)).await,
        Err(StorageError::Conflict { .. })
    ));
    writer.append_version(id, 2, version(0.03)).await?;
    assert_eq!(
        next(&mut events).await,
        Some(VersionEvent::Committed { id, version: 3 })
    );
    // The store restarts: notifications sent meanwhile are lost, so the listener resyncs.
    cluster.stop_server()?;
    cluster.start_server()?;
    assert_eq!(next(&mut events).await, Some(VersionEvent::Resync));
    writer.append_version(id, 3, version(0.04)).await?;
    assert_eq!(
        next(&mut events).await,
        Some(VersionEvent::Committed { id, version: 4 })
    );
    writer.close().await?;
    listener.close().await?;
    Ok(())
}

/// `writers` tasks append onto the same base at once, `rounds` times: each round exactly one
/// wins and every other gets `Conflict` naming the new latest version; nothing else fails.
async fn race(stores: &[Arc<dyn Storage>], id: i64, writers: usize) -> anyhow::Result<()> {
    let base = stores[0].latest(id).await?.expect("guide").version;
    let mut tasks = Vec::new();
    for w in 0..writers {
        let store = stores[w % stores.len()].clone();
        tasks.push(tokio::spawn(async move {
            store
                .append_version(id, base, version(1e-4 * w as f64))
                .await
        }));
    }
    let mut won = 0;
    for t in tasks {
        match t.await? {
            Ok(v) => {
                assert_eq!(v.version, base + 1);
                won += 1;
            }
            Err(StorageError::Conflict {
                expected, latest, ..
            }) => {
                assert_eq!(expected, base);
                assert_eq!(latest, base + 1);
            }
            Err(e) => panic!("{writers} concurrent writers: {e}"),
        }
    }
    assert_eq!(won, 1, "{writers} writers on base {base}: {won} won");
    assert_eq!(stores[0].latest(id).await?.unwrap().version, base + 1);
    Ok(())
}

async fn concurrent_appenders_on_one_pool(backend: Backend) -> anyhow::Result<()> {
    let db = fresh_database(backend).await?;
    let store = storage::open(&db.url).await?;
    let id = store.create_guide("raced", created()).await?.id;
    for writers in [8, 32] {
        for _ in 0..3 {
            race(std::slice::from_ref(&store), id, writers).await?;
        }
    }
    let versions = store.list_versions(id).await?.unwrap();
    let numbers: Vec<u32> = versions.iter().map(|v| v.version).collect();
    assert_eq!(numbers, (1..=7).collect::<Vec<_>>());
    // Writers on different guides do not conflict.
    let mut tasks = Vec::new();
    for w in 0..32 {
        let store = store.clone();
        tasks.push(tokio::spawn(async move {
            let g = store.create_guide(&format!("g{w}"), created()).await?;
            store.append_version(g.id, 1, version(0.01)).await
        }));
    }
    for t in tasks {
        assert_eq!(t.await??.version, 2);
    }
    assert_eq!(store.list_guides().await?.len(), 33);
    store.close().await?;
    Ok(())
}

/// Two pools on one database, as two server instances would have.
async fn concurrent_appenders_on_two_pools(backend: Backend) -> anyhow::Result<()> {
    let db = fresh_database(backend).await?;
    let a = storage::open(&db.url).await?;
    let b = storage::open(&db.url).await?;
    let id = a.create_guide("raced", created()).await?.id;
    for writers in [8, 32] {
        race(&[a.clone(), b.clone()], id, writers).await?;
    }
    assert_eq!(b.latest(id).await?.unwrap().version, 3);
    a.close().await?;
    b.close().await?;
    Ok(())
}

async fn versions_round_trip(backend: Backend) -> anyhow::Result<()> {
    let db = fresh_database(backend).await?;
    let store = storage::open(&db.url).await?;
    let v1 = store.create_guide("kept", created()).await?;
    let mut v = version(0.002);
    v.programming_time_s = Some(12.5);
    v.spec.parameterization = Parameterization::Chord;
    let v2 = store.append_version(v1.id, 1, v).await?;
    // What the store acknowledged is what it reads back, to the bit.
    assert_eq!(
        serde_json::to_value(store.version(v1.id, 1).await?.unwrap())?,
        serde_json::to_value(&v1)?
    );
    assert_eq!(
        serde_json::to_value(store.latest(v1.id).await?.unwrap())?,
        serde_json::to_value(&v2)?
    );
    assert!(store.version(v1.id, 3).await?.is_none());
    assert!(store.version(v1.id, u32::MAX).await?.is_none());
    assert!(store.latest(999).await?.is_none());
    assert!(matches!(
        store.append_version(999, 1, version(0.0)).await,
        Err(StorageError::NotFound { id: 999 })
    ));
    let list = store.list_guides().await?;
    assert_eq!(list.len(), 1);
    assert_eq!(list[0].latest_version, 2);
    assert_eq!(list[0].key_points, 4);
    assert_eq!(list[0].updated_at, v2.created_at);
    let versions = store.list_versions(v1.id).await?.unwrap();
    assert_eq!(versions[1].programming_time_s, Some(12.5));
    assert_eq!(versions[1].created_at, v2.created_at);
    assert!(store.list_versions(999).await?.is_none());
    let rec = storage::RecordingRow {
        session_id: "s1".into(),
        kind: vguide_shared::protocol::RecordingKind::KeyPoints,
        points: spec(2, 0.0).key_points,
        s: vec![],
        started_at_s: Some(1.0),
        finished_at_s: Some(2.0),
        finished: true,
        guide: Some((v1.id, 2)),
    };
    store.save_recording(rec.clone()).await?;
    store.save_recording(rec).await?;
    assert_eq!(store.count_recordings().await?, 2);
    assert!(store.delete_guide(v1.id).await?);
    assert!(!store.delete_guide(v1.id).await?);
    // Recordings outlive their guide.
    assert_eq!(store.count_recordings().await?, 2);
    store.close().await?;
    Ok(())
}

fn row(id: &str) -> SessionRow {
    SessionRow {
        id: id.into(),
        token_sha256: token_sha256(&format!("token of {id}")),
        clock: ClockKind::Realtime,
        robot: storage::DEFAULT_ROBOT.into(),
        scenario: None,
        mode: Mode::Free,
        guide_id: None,
        guide_version: None,
        follow_latest: false,
        q: vec![0.0, -FRAC_PI_2, FRAC_PI_2, -FRAC_PI_2, -FRAC_PI_2, 0.0],
        gains: None,
        owner: None,
        owner_url: None,
        lease_until_unix_ms: None,
        updated_at_unix_ms: now_unix_ms(),
        tick: 0,
        guide_set: None,
    }
}

async fn session_summaries(backend: Backend) -> anyhow::Result<()> {
    let db = fresh_database(backend).await?;
    let store = storage::open(&db.url).await?;
    assert!(store.list_sessions().await?.is_empty());
    assert!(store.session("nope").await?.is_none());
    let a = row("a");
    let mut b = SessionRow {
        clock: ClockKind::Manual,
        robot: "panda".into(),
        scenario: Some("contour".into()),
        mode: Mode::GuidedTranslation,
        guide_id: Some(7),
        guide_version: Some(3),
        follow_latest: true,
        q: vec![0.1, -0.2, 0.3, -1e-300, 2.5, 1.0 / 3.0, -0.7],
        gains: Some(Gains {
            vm_damping: 7.25,
            max_force_n: 0.1 + 0.2,
            ..Gains::default()
        }),
        owner: Some("instance-1".into()),
        owner_url: Some("http://127.0.0.1:8081".into()),
        lease_until_unix_ms: Some(now_unix_ms() + 5000),
        tick: 123_456_789_012,
        guide_set: Some(storage::StoredGuideSet {
            members: vec![
                storage::StoredMember {
                    id: 7,
                    version: 3,
                    follow: true,
                },
                storage::StoredMember {
                    id: 9,
                    version: 1,
                    follow: false,
                },
            ],
            params: vguide_shared::protocol::BlendParams {
                blend: vguide_shared::protocol::BlendMode::Nearest,
                sigma_m: 0.0125,
                ..Default::default()
            },
            library: Some(4),
        }),
        ..row("b")
    };
    store.upsert_session(&b).await?;
    store.upsert_session(&a).await?;
    assert_eq!(store.list_sessions().await?, vec![a.clone(), b.clone()]);
    assert_eq!(store.session("b").await?, Some(b.clone()));
    // Upsert replaces every field.
    b.mode = Mode::Soft;
    b.guide_version = Some(4);
    b.q[0] = 0.125;
    b.owner = Some("instance-2".into());
    b.owner_url = None;
    b.lease_until_unix_ms = None;
    b.scenario = None;
    b.updated_at_unix_ms += 1000;
    b.guide_set = None;
    store.upsert_session(&b).await?;
    assert_eq!(store.session("b").await?, Some(b.clone()));
    assert_eq!(store.list_sessions().await?.len(), 2);
    // Rows both backends refuse alike, before any SQL.
    for (bad, field) in [
        (
            SessionRow {
                token_sha256: "not a hash".into(),
                ..row("c")
            },
            "token_sha256",
        ),
        (
            SessionRow {
                q: vec![0.0, f64::NAN],
                ..row("c")
            },
            "q",
        ),
        (
            SessionRow {
                guide_version: Some(2),
                ..row("c")
            },
            "guide_version",
        ),
        (
            SessionRow {
                guide_id: Some(1),
                guide_version: Some(0),
                ..row("c")
            },
            "guide_version",
        ),
    ] {
        match store.upsert_session(&bad).await {
            Err(StorageError::InvalidRow { field: f, .. }) => assert_eq!(f, field),
            other => panic!("{field}: {other:?}"),
        }
    }
    assert!(store.session("c").await?.is_none());
    assert!(store.delete_session("a").await?);
    assert!(!store.delete_session("a").await?);
    assert_eq!(store.list_sessions().await?, vec![b.clone()]);
    // Claims: the owner renews; another instance cannot take a live lease, can take an
    // expired one, and then the first cannot renew.
    let t = now_unix_ms();
    let mut mine = SessionRow {
        owner: Some("A".into()),
        lease_until_unix_ms: Some(t + 5000),
        updated_at_unix_ms: t,
        ..row("d")
    };
    assert!(store.claim_session(&mine).await?, "a new summary is free");
    mine.q[0] = 0.5;
    assert!(store.claim_session(&mine).await?, "the owner renews");
    let mut theirs = SessionRow {
        owner: Some("B".into()),
        lease_until_unix_ms: Some(t + 9000),
        updated_at_unix_ms: t + 4000,
        ..row("d")
    };
    assert!(
        !store.claim_session(&theirs).await?,
        "a live lease is not free"
    );
    assert_eq!(store.session("d").await?, Some(mine.clone()));
    theirs.updated_at_unix_ms = t + 5001;
    assert!(
        store.claim_session(&theirs).await?,
        "an expired lease is free"
    );
    mine.updated_at_unix_ms = t + 5002;
    assert!(!store.claim_session(&mine).await?, "the old owner lost it");
    assert_eq!(store.session("d").await?, Some(theirs));
    assert!(store.delete_session("d").await?);
    store.ping().await?;
    store.close().await?;
    // Summaries survive a reopen.
    let store = storage::open(&db.url).await?;
    assert_eq!(store.list_sessions().await?, vec![b]);
    store.close().await?;
    Ok(())
}

/// Postgres down: every call is `Unavailable` (not a database error), within the acquire
/// timeout; back up: the same pool works again.
#[tokio::test]
async fn postgres_going_down_and_up_is_unavailable_then_fine() -> anyhow::Result<()> {
    let cluster = tokio::task::spawn_blocking(|| pg::PgCluster::start(pg::TEST_SETTINGS)).await??;
    let url = cluster.create_database()?;
    let store = storage::open(&url).await?;
    let id = store.create_guide("before", created()).await?.id;
    store.upsert_session(&row("s")).await?;
    cluster.stop_server()?;
    let t0 = std::time::Instant::now();
    for r in [
        store.latest(id).await.map(|_| ()),
        store.append_version(id, 1, version(0.01)).await.map(|_| ()),
        store.list_sessions().await.map(|_| ()),
        store.ping().await,
    ] {
        assert!(
            matches!(r, Err(StorageError::Unavailable { .. })),
            "store down: {r:?}"
        );
    }
    assert!(t0.elapsed().as_secs_f64() < 4.0 * 3.5, "{:?}", t0.elapsed());
    cluster.start_server()?;
    assert_eq!(store.latest(id).await?.unwrap().version, 1);
    assert_eq!(store.append_version(id, 1, version(0.01)).await?.version, 2);
    assert_eq!(store.list_sessions().await?.len(), 1);
    store.close().await?;
    // Nothing listens: opening fails as Unavailable too.
    let port = cluster.port;
    drop(cluster);
    match storage::open(&format!("postgres://postgres@127.0.0.1:{port}/x")).await {
        Err(StorageError::Unavailable { .. }) => {}
        Err(e) => panic!("open with nothing listening: {e}"),
        Ok(_) => panic!("open with nothing listening succeeded"),
    }
    Ok(())
}
