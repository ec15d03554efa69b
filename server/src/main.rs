//! `vguide-server`: see `vguide-server --help` and the README.

use anyhow::Context;
use clap::Parser;
use vguide_server::config::Config;

fn main() -> anyhow::Result<()> {
    let config = Config::parse();
    config.check_exposure().map_err(anyhow::Error::msg)?;
    config.check_priorities().map_err(anyhow::Error::msg)?;
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_new(&config.log).context("--log filter")?,
        )
        .init();
    place_threads(&config);
    let mut rt = tokio::runtime::Builder::new_multi_thread();
    rt.enable_all();
    if let Some(n) = config.async_workers {
        rt.worker_threads(n.max(1));
    }
    if config.async_fifo_priority > 0 {
        let prio = config.async_fifo_priority;
        // Every thread of the runtime (workers and its blocking pool), once, at its start.
        rt.on_thread_start(move || {
            if let Err(e) = vguide_server::rtprio::set_current_thread_fifo(prio) {
                tracing::warn!(priority = prio, error = %e, "--async-fifo-priority: cannot give the async runtime SCHED_FIFO; it runs under the normal scheduler");
            }
        });
    }
    rt.build()
        .context("starting the async runtime")?
        .block_on(run(config))
}

/// Where threads run: the main thread's CPUs (`--async-cpus`) are inherited by every thread
/// started after it (the async runtime, the compute pool, recording writers); the real-time
/// workers take `--rt-cpus` and `--rt-fifo-priority` when they start.
fn place_threads(config: &Config) {
    use vguide_server::rtprio;
    if config.mlockall
        && let Err(e) = rtprio::lock_memory()
    {
        tracing::warn!(error = %e, "--mlockall: cannot lock memory; pages may fault");
    }
    if !config.async_cpus.is_empty()
        && let Err(e) = rtprio::set_current_thread_cpus(&config.async_cpus)
    {
        tracing::warn!(cpus = ?config.async_cpus, error = %e, "--async-cpus: cannot pin");
    }
    rtprio::set_rt_placement(rtprio::RtPlacement {
        rt_cpus: config.rt_cpus.clone(),
        fifo_priority: (config.rt_fifo_priority > 0).then_some(config.rt_fifo_priority),
        spin_ns: config.rt_spin_us * 1_000,
    });
}

async fn run(config: Config) -> anyhow::Result<()> {
    let listener = tokio::net::TcpListener::bind(config.bind)
        .await
        .with_context(|| format!("binding {}", config.bind))?;
    tracing::info!(addr = %listener.local_addr()?, database = %vguide_server::storage::redact(&config.database_url()), web_dir = %config.web_dir.display(), "vguide-server listening");
    vguide_server::serve(config, listener, shutdown_signal()).await
}

/// SIGINT or SIGTERM.
async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
    tracing::info!("shutting down");
}
