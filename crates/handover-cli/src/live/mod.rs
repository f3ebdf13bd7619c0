//! `handover live`: a local web server where a person is the receiver. The page
//! (assets/live.{html,js,css}, drawing with report.js's `HandoverScene`) talks to the server over
//! a WebSocket; each connection runs one try ([`session`]) paced at the chosen fraction of real
//! time, the person's load and grip fed to a recorded receiver as they come; each try can be
//! saved as a recording and a scenario that replays it. The messages, rates and limits:
//! [`protocol`] and docs/live.md.
//!
//! - [`protocol`]: the client's messages and the limits;
//! - [`session`]: one try and one connection, without I/O;
//! - [`server`]: the axum routes and the WebSocket loop.

pub mod protocol;
pub mod server;
pub mod session;

use crate::cli::LiveArgs;
use crate::error::CliError;
use std::io::Write as _;
use std::net::Ipv4Addr;

/// Runs `handover live`: listens on 127.0.0.1, prints the address and serves until Ctrl-C.
pub fn live(args: &LiveArgs) -> Result<(), CliError> {
    let presets = session::live_presets();
    if !presets.contains(&args.preset.as_str()) {
        return Err(CliError::bad_input(format!(
            "--preset {}: expected a preset with a receiver: {}",
            args.preset,
            presets.join(", ")
        )));
    }
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_io()
        .enable_time()
        .build()
        .map_err(|e| CliError::Other(anyhow::anyhow!("cannot start the server's runtime: {e}")))?;
    runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind((Ipv4Addr::LOCALHOST, args.port))
            .await
            .map_err(|e| {
                CliError::bad_input(format!(
                    "--port {}: cannot listen on 127.0.0.1:{}: {e}",
                    args.port, args.port
                ))
            })?;
        let address = listener
            .local_addr()
            .map_err(|e| CliError::Other(e.into()))?;
        println!("handover live: open http://{address}/ (Ctrl-C stops the server)");
        let _ = std::io::stdout().flush();
        server::serve(listener, &args.preset, async {
            let _ = tokio::signal::ctrl_c().await;
        })
        .await
        .map_err(|e| CliError::Other(anyhow::anyhow!("the server stopped: {e}")))?;
        println!("handover live: stopped");
        Ok(())
    })
}
