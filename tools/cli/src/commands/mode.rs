//! `kalmap mode`: ask the running estimator to switch mode, and wait for its answer.

use anyhow::{Context, Result, bail};
use kalmap_protocol::{Association, EstimatorMode, ModeRequest, services, static_str};
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[derive(Debug, clap::Args)]
#[command(
    mut_arg("domain", |a| a.help(
        "Isolation domain of the process group"
    ))
)]
pub struct ModeArgs {
    /// The mode to switch to: localization, slam or prior-slam.
    pub mode: EstimatorMode,
    /// Prior file for prior-slam (`id x y var_xx var_xy var_yy` or MRCLAM's
    /// Landmark_Groundtruth.dat). Default: the world's priors.
    #[arg(long)]
    pub prior: Option<PathBuf>,
    /// Map file for localization (same format). Default: the frozen SLAM map, or the world's.
    #[arg(long)]
    pub map: Option<PathBuf>,
    /// Data association to use from now on (keep, known, nn, jcbb).
    #[arg(long, default_value = "keep")]
    pub association: Association,
    #[command(flatten)]
    pub domain: kalmap_node::args::Domain,
    /// Seconds to wait for the estimator's answer.
    #[arg(long, default_value_t = 5.0)]
    pub timeout_s: f64,
    /// Print the reply as one JSON object.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, serde::Serialize)]
struct ModeOutcome {
    accepted: bool,
    previous_mode: String,
    new_mode: String,
    first_estimate_seq: u64,
    reason: String,
    round_trip_us: u64,
}

fn absolute(path: &std::path::Path) -> Result<String> {
    let path = std::fs::canonicalize(path)
        .with_context(|| format!("{} cannot be opened", path.display()))?;
    path.to_str()
        .map(str::to_owned)
        .context("path is not valid UTF-8")
}

fn mode_name(code: u32) -> String {
    EstimatorMode::try_from(code)
        .map_or_else(|_| format!("unknown({code})"), |m| m.as_str().to_owned())
}

/// Returns the process exit code: 0 accepted, 1 refused or no answer.
pub fn execute(args: ModeArgs) -> Result<std::process::ExitCode> {
    let node = kalmap_protocol::create_node(&args.domain.name, "kalmap-mode")?;
    let client = services::mode_service(&node)?
        .client_builder()
        .create()
        .context("mode client")?;
    let request_notifier = services::mode_request_events(&node)?
        .notifier_builder()
        .create()
        .context("mode notifier")?;
    let reply_listener = services::mode_reply_events(&node)?
        .listener_builder()
        .create()
        .context("reply listener")?;
    let seq = Instant::now().elapsed().as_nanos() as u64 ^ u64::from(std::process::id());
    let mut request = ModeRequest::new(seq, args.mode, args.association);
    if let Some(p) = &args.prior {
        request = request.with_prior_path(&absolute(p)?)?;
    }
    if let Some(m) = &args.map {
        request = request.with_map_path(&absolute(m)?)?;
    }
    let started = Instant::now();
    let pending = client
        .send_copy(request)
        .context("sending the mode request")?;
    if pending.number_of_server_connections() == 0 {
        bail!("no estimator is running in domain {:?}", args.domain.name);
    }
    let _ = request_notifier.notify();
    let deadline = started + Duration::from_secs_f64(args.timeout_s.max(0.0));
    loop {
        if let Some(reply) = pending.receive().context("receiving the reply")? {
            let outcome = ModeOutcome {
                accepted: reply.is_accepted(),
                previous_mode: mode_name(reply.previous_mode),
                new_mode: mode_name(reply.new_mode),
                first_estimate_seq: reply.first_estimate_seq,
                reason: static_str(&reply.reason).into_owned(),
                round_trip_us: started.elapsed().as_micros() as u64,
            };
            if args.json {
                println!("{}", serde_json::to_string(&outcome)?);
            } else if outcome.accepted {
                println!(
                    "{} → {} from estimate seq {} ({} µs)",
                    outcome.previous_mode,
                    outcome.new_mode,
                    outcome.first_estimate_seq,
                    outcome.round_trip_us
                );
            } else {
                eprintln!(
                    "refused: {} (still {})",
                    outcome.reason, outcome.previous_mode
                );
            }
            return Ok(if outcome.accepted {
                std::process::ExitCode::SUCCESS
            } else {
                std::process::ExitCode::FAILURE
            });
        }
        let now = Instant::now();
        if now >= deadline {
            bail!(
                "the estimator did not answer within {:.1} s",
                args.timeout_s
            );
        }
        reply_listener
            .timed_wait(|_| {}, (deadline - now).min(Duration::from_millis(50)))
            .context("waiting for the reply")?;
    }
}
