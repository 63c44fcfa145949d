//! The estimator process: receives odometry and scans, puts them in stamp order, runs the EKF,
//! publishes the estimate after every scan and the full state every few, and serves mode
//! requests between updates. Event-driven: it sleeps in a WaitSet until an input, a request or
//! its housekeeping interval wakes it.

mod checkpoint;
mod convert;
#[cfg(test)]
mod fuzz;
mod join;
mod limits;
mod mode_server;
#[allow(unsafe_code)] // the state is written in place in its iceoryx2 loan
mod publish;
mod rejections;
mod reorder;
mod scoring;
use kalmap_wire as wire;

use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use kalmap_ekf::{Estimator, Mode};
use kalmap_protocol::services;
use kalmap_run_setup::filter_source::FilterSource;
use reorder::ReorderBuffer;
use std::time::{Duration, Instant};

/// kalmap EKF estimator: localization, SLAM or prior-SLAM over the group's odometry and scans.
#[derive(Debug, clap::Parser)]
#[command(
    name = "kalmap-estimator", version, about,
    mut_arg("dataset", |a| a.help(
        "The world whose noise models, map and priors configure the filter: \
         `sim:<scenario>`, `sim:<file.toml>`, or a recorded dataset, `mrclam:<DatasetN \
         dir>` (with `--robot`) or `victoria-park:<dir>`, set up as `kalmap eval` sets it \
         up"
    )),
    mut_arg("dataset_config", |a| a.help(
        "A recorded dataset's configuration file, as `kalmap eval --dataset-config` reads \
         it (noise, update, σ of the first pose: the keys it names replace the documented \
         defaults; `kalmap eval --print-config` prints them). Give the robot and the \
         sensor the same file"
    ))
)]
pub struct Args {
    #[command(flatten)]
    pub domain: kalmap_node::args::Domain,
    #[command(flatten)]
    pub dataset: kalmap_node::args::Dataset,
    /// MRCLAM: which robot (1..5).
    #[arg(long, default_value_t = 1)]
    pub robot: u32,
    /// Seed of the world (its surveyed map and priors derive from it).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Mode to start in.
    #[arg(long, default_value = "slam")]
    pub mode: Mode,
    /// Data association: known (the sensor's ids), nn or jcbb.
    #[arg(long, default_value = "known")]
    pub association: kalmap_ekf::AssociationMethod,
    /// Where the Jacobians are evaluated in slam and prior-slam: `current` (the plain EKF),
    /// `first-estimates` (FEJ) or `observability-constrained` (OC-EKF), as `kalmap eval
    /// --linearisation`. Default: the world's (MRCLAM `observability-constrained`, Victoria
    /// Park `first-estimates`, a scenario TOML's `linearisation`, else `current`).
    #[arg(long)]
    pub linearisation: Option<kalmap_ekf::Linearisation>,
    #[command(flatten)]
    pub dataset_config: kalmap_node::args::DatasetConfig,
    /// How slam updates P: `dense`, or `compressed` (the compressed EKF: the same estimate to
    /// rounding, much cheaper on large maps), as `kalmap eval --covariance`. Default: the
    /// world's (compressed on Victoria Park, else dense).
    #[arg(long)]
    pub covariance: Option<kalmap_ekf::CovarianceForm>,
    /// Publish the full state (mean + covariance) after every N-th estimate.
    #[arg(long, default_value_t = 10)]
    pub state_every: u64,
    /// Wall-clock time a silent input stream may hold the other back, in ms; inputs it sends
    /// later than what was released meanwhile are dropped (`stamp_too_old`). Live, this is
    /// how long a dead sensor delays the estimate. Under `--rate max`, where the producers
    /// wait for the estimator anyway, use a few seconds (3000) so a starved sensor on a loaded
    /// machine loses nothing.
    #[arg(long, default_value_t = 500)]
    pub stall_timeout_ms: u64,
    #[command(flatten)]
    pub limits: limits::InputLimits,
    /// Checkpoint file: the full filter state is written there atomically every
    /// `--checkpoint-every` updates and on shutdown. If the file exists at start, the
    /// estimator resumes from it and says so in its estimates: it processes the inputs it
    /// missed while it was down from the inputs' history (the last 512 of each), and if that
    /// does not reach back to the checkpoint, predicts across the rest with the last control
    /// and flags it (`controls_missed`). A corrupt or mismatched file is refused and the
    /// estimator exits with the reason (delete the file to start fresh).
    #[arg(long, value_name = "FILE")]
    pub checkpoint: Option<std::path::PathBuf>,
    /// Updates (estimates) between two checkpoints.
    #[arg(long, default_value_t = 20, value_name = "K")]
    pub checkpoint_every: u64,
}

/// Everything the loop mutates.
pub(crate) struct Core {
    pub source: FilterSource,
    pub estimator: Estimator,
    pub reorder: ReorderBuffer,
    pub instance: u64,
    /// Seq of the next estimate to publish.
    pub next_estimate_seq: u64,
    /// Seq of the last input processed (odometry or scan).
    pub last_input_seq: u64,
    /// The first input came after the scenario's start: the filter was placed on the truth.
    pub joined_late: bool,
    pub initialised: bool,
    /// What inputs may be, and what was refused.
    pub limits: limits::InputLimits,
    pub rejections: rejections::Rejections,
    /// Checkpoint bookkeeping (resumed or not, the last input processed).
    pub resume: checkpoint::Resume,
    /// Warnings given so far that a late joiner cannot start without ground truth.
    pub no_truth_warnings: u128,
    /// The newest queued stamp when global initialisation was last tried (a late joiner
    /// without truth).
    pub located_at_ns: Option<u64>,
    /// Association scored against the scans' truth ids.
    pub scoring: scoring::Scoring,
    /// The estimator's recoveries when the last estimate went out (the next one after a
    /// recovery carries `RECOVERED`).
    pub published_recoveries: u64,
}

fn instance_id() -> u64 {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    nanos ^ (u64::from(std::process::id()) << 32)
}

pub fn run(args: Args) -> Result<()> {
    args.limits.check()?;
    let mut source = FilterSource::open(
        &args.dataset.spec,
        args.robot,
        args.seed,
        args.linearisation,
        kalmap_run_setup::filter_source::ConfigSource::file(args.dataset_config.path.as_deref()),
    )?;
    if let Some(form) = args.covariance {
        source.set_covariance(form);
    }
    let estimator = source.initial(args.mode, args.association)?;

    let mut core = Core {
        source,
        estimator,
        reorder: ReorderBuffer::new(
            Duration::from_millis(args.stall_timeout_ms),
            Duration::from_secs_f64(args.limits.max_stamp_jump_s),
        ),
        instance: instance_id(),
        next_estimate_seq: 0,
        last_input_seq: 0,
        joined_late: false,
        initialised: false,
        limits: args.limits,
        rejections: rejections::Rejections::default(),
        resume: checkpoint::Resume::default(),
        no_truth_warnings: 0,
        located_at_ns: None,
        scoring: scoring::Scoring::default(),
        published_recoveries: 0,
    };
    let mut checkpointer = args.checkpoint.as_ref().map(|path| {
        checkpoint::Checkpointer::new(
            path.clone(),
            args.checkpoint_every,
            &args.dataset.spec,
            args.seed,
        )
    });
    if let Some(c) = &checkpointer {
        let fresh = core.source.initial(args.mode, args.association)?.into_ekf();
        let loaded = c.load(fresh).with_context(|| {
            format!(
                "refusing the checkpoint {} (delete it to start fresh)",
                c.path.display()
            )
        })?;
        if let Some((body, estimator)) = loaded {
            let writer = body.process.writer_instance;
            checkpoint::apply(&mut core, body, estimator);
            tracing::info!(
                checkpoint = %c.path.display(),
                stamp_ns = ?core.estimator.last_stamp_ns(),
                mode = %core.estimator.ekf().mode(),
                landmarks = core.estimator.ekf().state().landmark_count(),
                previous_instance = writer,
                instance = core.instance,
                "estimator resumed from its checkpoint"
            );
        }
    }
    if !core.resume.resumed {
        tracing::info!(domain = %args.domain.name, dataset = %args.dataset.spec, mode = %args.mode, instance = core.instance, "estimator started fresh");
    }
    // A resumed estimator takes the inputs' whole history: it holds what was sent while no
    // estimator listened (what the checkpoint already has is skipped). A fresh one starts from
    // the newest input, as it has no state the older ones could update.
    let history = if core.resume.resumed {
        services::qos::INPUT_HISTORY
    } else {
        1
    };
    // The checkpoint is read before the node exists, so the input subscribers can be the first
    // ports created: the group's producers may already be sending.
    let node = kalmap_protocol::create_node(&args.domain.name, "estimator")?;
    let odometry = services::odometry_service(&node)?
        .subscriber_builder()
        .history_request(history)
        .create()
        .context("odometry subscriber")?;
    let scans = services::scan_service(&node)?
        .subscriber_builder()
        .history_request(history)
        .create()
        .context("scan subscriber")?;
    let truth = services::ground_truth_service(&node)?
        .subscriber_builder()
        .history_request(1)
        .create()
        .context("truth subscriber")?;
    let odometry_listener = services::odometry_events(&node)?
        .listener_builder()
        .create()
        .context("odometry listener")?;
    let scan_listener = services::scan_events(&node)?
        .listener_builder()
        .create()
        .context("scan listener")?;
    let mut publisher = publish::Publisher::new(&node, args.state_every)?;
    let mode = mode_server::ModeServer::new(&node)?;

    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .context("waitset")?;
    let odometry_guard = waitset
        .attach_notification(&odometry_listener)
        .context("attach odometry")?;
    let scan_guard = waitset
        .attach_notification(&scan_listener)
        .context("attach scans")?;
    let mode_guard = waitset
        .attach_notification(mode.listener())
        .context("attach mode requests")?;
    let tick_guard = waitset
        .attach_interval(Duration::from_millis(50))
        .context("attach interval")?;
    let ports = Ports {
        odometry,
        scans,
        truth,
    };

    let result = kalmap_protocol::event_loop::run_until_error(&waitset, |id| -> Result<()> {
        if id.has_event_from(&odometry_guard) {
            odometry_listener
                .try_wait(|_| {})
                .context("odometry listener")?;
        }
        if id.has_event_from(&scan_guard) {
            scan_listener.try_wait(|_| {}).context("scan listener")?;
        }
        // Requests first: a switch lands between the inputs processed before and after it.
        if id.has_event_from(&mode_guard) || id.has_event_from(&tick_guard) {
            mode.serve(&mut core)?;
            publisher.update_connections();
        }
        ports.step(&mut core, &mut publisher, checkpointer.as_mut())
    })?
    .context("waitset")?;
    if let Some(c) = checkpointer.as_mut().filter(|_| core.initialised) {
        c.write(&core)?;
        tracing::info!(checkpoint = %c.path.display(), written = c.written, "final checkpoint written");
    }
    tracing::info!(
        ?result,
        processed = core.estimator.inputs_processed(),
        "estimator stopping"
    );
    Ok(())
}

struct Ports {
    odometry: iceoryx2::port::subscriber::Subscriber<ipc::Service, kalmap_protocol::Odometry, ()>,
    scans: iceoryx2::port::subscriber::Subscriber<ipc::Service, kalmap_protocol::Scan, ()>,
    truth: iceoryx2::port::subscriber::Subscriber<ipc::Service, kalmap_protocol::GroundTruth, ()>,
}

impl Ports {
    /// Drains the inputs, then processes whatever the reorder buffer releases.
    fn step(
        &self,
        core: &mut Core,
        publisher: &mut publish::Publisher,
        mut checkpointer: Option<&mut checkpoint::Checkpointer>,
    ) -> Result<()> {
        let now = Instant::now();
        while let Some(sample) = self.odometry.receive().context("receiving odometry")? {
            // History can hand a resumed estimator inputs its checkpoint already holds.
            if !core
                .resume
                .already_processed(sample.stamp_ns, 0, sample.seq)
            {
                if let Some(missed) = core.resume.first_new_control(sample.seq) {
                    if missed == 0 {
                        tracing::info!(
                            seq = sample.seq,
                            "the inputs' history covers the gap since the checkpoint"
                        );
                    } else {
                        tracing::warn!(
                            seq = sample.seq,
                            missed,
                            "controls sent after the checkpoint are no longer in the inputs' history: predicting across them with the last control"
                        );
                    }
                }
                convert::queue_odometry(core, &sample, now);
            }
        }
        while let Some(sample) = self.scans.receive().context("receiving scans")? {
            if !core
                .resume
                .already_processed(sample.stamp_ns, 1, sample.seq)
            {
                convert::queue_scan(core, &sample, now);
            }
        }
        if !core.initialised {
            join::initialise(core, &self.truth)?;
        } else {
            // Keep the truth buffer drained; only a late join reads it.
            while self.truth.receive().context("receiving truth")?.is_some() {}
        }
        while core.initialised {
            let Some((seq, input)) = core.reorder.pop_ready(Instant::now()) else {
                break;
            };
            if let Some(kalmap_ekf::Input::Control { control, .. }) =
                core.reorder.take_control_before_start()
            {
                core.estimator.set_control(control);
            }
            let is_scan = matches!(input, kalmap_ekf::Input::Scan { .. });
            let stamp_ns = input.stamp_ns();
            // An empty scan carries no measurement: it moves the sensor's clock on and gets
            // the estimate published, but leaves the filter as it is (as in `kalmap eval`,
            // whose inputs have no empty scans).
            let clock_only = matches!(&input, kalmap_ekf::Input::Scan { observations, .. } if observations.is_empty());
            if !clock_only {
                match core.estimator.process(&input) {
                    Ok(fates) if is_scan => {
                        core.scoring
                            .processed(stamp_ns, seq, &fates, core.estimator.ekf());
                    }
                    Ok(_) => {}
                    Err(e) => {
                        // Cannot happen after the reorder buffer; counted like any late input.
                        let reason = kalmap_protocol::Rejection::StampTooOld;
                        core.rejections
                            .refuse_message(reason, "input", seq, &e.to_string());
                        continue;
                    }
                }
            }
            core.last_input_seq = seq;
            core.resume.last_input = Some((stamp_ns, u8::from(is_scan), seq));
            if !is_scan {
                core.resume.last_odometry_seq = Some(seq);
            }
            if is_scan {
                publisher.publish(core)?;
                publisher.notify_estimates(false);
                if let Some(c) = checkpointer.as_deref_mut() {
                    c.after_update(core);
                }
            }
        }
        // Whatever was published in this wake-up is notified before the estimator sleeps.
        publisher.notify_estimates(true);
        Ok(())
    }
}
