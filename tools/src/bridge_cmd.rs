//! `shieldpose bridge`: the support PC's link to the surface (thin over `shieldpose-bridge`;
//! see tools/FACE.md).

use crate::Failure;
use crate::subscribe_cmd::init_tracing;
use shieldpose_config::bridge::BridgeConfig;
use std::path::PathBuf;

/// Arguments of `shieldpose bridge`.
#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    /// Bridge config (TOML, see config/examples/bridge.toml): face and PC names, rates, Zenoh
    /// endpoint and certificates.
    #[arg(long, value_name = "FILE.toml")]
    config: PathBuf,
    /// Daemon instance (overrides `ipc.instance`).
    #[arg(long, value_name = "NAME")]
    instance: Option<String>,
    /// Print the Zenoh configuration generated from the file (JSON) and exit.
    #[arg(long)]
    print_zenoh_config: bool,
    /// Log filter (tracing env-filter syntax).
    #[arg(long, default_value = "info")]
    log: String,
}

/// Runs the bridge until SIGTERM/SIGINT and prints its counters.
pub fn run_bridge(a: BridgeArgs) -> Result<(), Failure> {
    init_tracing(&a.log);
    let mut cfg = BridgeConfig::load(&a.config)?;
    if let Some(i) = a.instance {
        cfg.instance = Some(i).filter(|i| !i.is_empty());
    }
    if a.print_zenoh_config {
        let json = shieldpose_bridge::zconf::config_json(&cfg.zenoh, &cfg.face);
        println!("{}", serde_json::to_string_pretty(&json).map_err(anyhow::Error::from)?);
        return Ok(());
    }
    let s = shieldpose_bridge::run::run(&cfg).map_err(|e| Failure::Usage(e.into()))?;
    println!(
        "attitudes in {} sent {} superseded {} from history {} stats sent {} alarms sent {} (replays {}) put errors {} targets forwarded {} refused {}",
        s.attitudes_in,
        s.attitudes_sent,
        s.attitudes_superseded,
        s.attitudes_from_history,
        s.stats_sent,
        s.alarms_sent,
        s.alarm_replays,
        s.put_errors,
        s.targets_forwarded,
        s.targets_refused
    );
    Ok(())
}
