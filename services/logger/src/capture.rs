//! The iceoryx2 side of the logger: one subscriber + listener per topic, one WaitSet.
//!
//! The loop sleeps in the WaitSet until a publisher notifies (every kalmap publisher
//! notifies the same-named event service after sending) or the poll interval fires. On
//! every wakeup all listeners are drained and all subscribers are read until empty. The
//! interval exists because history samples for a late joiner arrive *without* an event
//! (they are pushed when the publisher next updates its connections) and to apply the
//! time-based flush; it is not a busy poll.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{CallbackProgression, Node, WaitSetBuilder};
use iceoryx2::waitset::WaitSetRunResult;
use kalmap_protocol::services::{self, qos};
use kalmap_protocol::{Estimate, GroundTruth, Ipc, Odometry, ProtocolError, Scan, StateHeader};
use serde::Serialize;
use thiserror::Error;

use kalmap_recording::gaps::SeqEvent;
use kalmap_recording::recorder::{RecordError, Recorder};
use kalmap_recording::state_json::StateJson;
use kalmap_recording::topics::{self, Topic};
use kalmap_recording::viz::{Visualizer, VizMessage};

#[derive(Debug, Error)]
pub enum CaptureError {
    #[error(transparent)]
    Protocol(#[from] ProtocolError),
    #[error(transparent)]
    Record(#[from] RecordError),
    /// The cause is in the message, not chained as a source, so it is printed once either way.
    #[error("serializing a visualization message: {0}")]
    Viz(serde_json::Error),
    #[error("iceoryx2 {what}: {detail}")]
    Ipc { what: &'static str, detail: String },
}

impl From<serde_json::Error> for CaptureError {
    fn from(e: serde_json::Error) -> Self {
        Self::Viz(e)
    }
}

fn ipc_err(what: &'static str) -> impl Fn(&dyn core::fmt::Debug) -> CaptureError {
    move |e| CaptureError::Ipc {
        what,
        detail: format!("{e:?}"),
    }
}

/// Why the capture loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// SIGINT.
    Interrupt,
    /// SIGTERM.
    Termination,
}

/// Messages that carry `stamp_ns` and `seq` (all fixed-size kalmap messages).
pub trait Stamped {
    fn stamp_seq(&self) -> (u64, u64);
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn stamp_seq(&self) -> (u64, u64) {
                (self.stamp_ns, self.seq)
            }
        }
    )*};
}
stamped!(Odometry, GroundTruth, Scan, Estimate);

/// How a message goes into the file: as it is, except estimates (their landmarks only when
/// they changed, [`kalmap_recording::estimate_json`]).
pub trait Recordable: Serialize + Stamped + Sized {
    fn record_into(
        &self,
        rec: &mut Recorder,
        topic: &Topic,
        publisher: u128,
    ) -> Result<SeqEvent, RecordError> {
        let (stamp, seq) = self.stamp_seq();
        rec.record(topic, publisher, seq, stamp, self)
    }
}

impl Recordable for Odometry {}
impl Recordable for GroundTruth {}
impl Recordable for Scan {}

impl Recordable for Estimate {
    fn record_into(
        &self,
        rec: &mut Recorder,
        _topic: &Topic,
        publisher: u128,
    ) -> Result<SeqEvent, RecordError> {
        rec.record_estimate(publisher, self)
    }
}

/// Messages the visualization channels are derived from.
pub trait Visualize {
    fn visualize(
        &self,
        _viz: &mut Visualizer,
        _out: &mut Vec<VizMessage>,
    ) -> Result<(), serde_json::Error> {
        Ok(())
    }
}

impl Visualize for Odometry {}
impl Visualize for Scan {}

impl Visualize for Estimate {
    fn visualize(
        &self,
        viz: &mut Visualizer,
        out: &mut Vec<VizMessage>,
    ) -> Result<(), serde_json::Error> {
        viz.on_estimate(self, out)
    }
}

impl Visualize for GroundTruth {
    fn visualize(
        &self,
        viz: &mut Visualizer,
        out: &mut Vec<VizMessage>,
    ) -> Result<(), serde_json::Error> {
        viz.on_ground_truth(self, out)
    }
}

/// Where drained samples go: the file, and the visualizer that derives more for it.
pub struct Sink<'a> {
    pub recorder: &'a mut Recorder,
    pub visualizer: &'a mut Visualizer,
    scratch: Vec<VizMessage>,
}

impl<'a> Sink<'a> {
    pub fn new(recorder: &'a mut Recorder, visualizer: &'a mut Visualizer) -> Self {
        Self {
            recorder,
            visualizer,
            scratch: Vec::new(),
        }
    }

    fn derive(&mut self, msg: &impl Visualize) -> Result<(), CaptureError> {
        self.scratch.clear();
        msg.visualize(self.visualizer, &mut self.scratch)?;
        for m in &self.scratch {
            self.recorder.record_viz(m)?;
        }
        Ok(())
    }
}

/// One recorded topic on the iceoryx2 side.
trait Tap {
    fn listener(&self) -> &Listener<Ipc>;
    /// Record everything queued; returns the number of messages.
    fn drain(&self, sink: &mut Sink) -> Result<usize, CaptureError>;
}

struct FixedTap<T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static> {
    topic: Topic,
    subscriber: Subscriber<Ipc, T, ()>,
    listener: Listener<Ipc>,
}

impl<T> Tap for FixedTap<T>
where
    T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Recordable + Visualize + 'static,
{
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    fn drain(&self, sink: &mut Sink) -> Result<usize, CaptureError> {
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive")(&e))?
        {
            let publisher = sample.header().publisher_id().value();
            sample.record_into(sink.recorder, &self.topic, publisher)?;
            sink.derive(&*sample)?;
            n += 1;
        }
        Ok(n)
    }
}

struct StateTap {
    subscriber: Subscriber<Ipc, [f64], StateHeader>,
    listener: Listener<Ipc>,
}

impl Tap for StateTap {
    fn listener(&self) -> &Listener<Ipc> {
        &self.listener
    }

    fn drain(&self, sink: &mut Sink) -> Result<usize, CaptureError> {
        let rec = &mut *sink.recorder;
        let mut n = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| ipc_err("receive")(&e))?
        {
            let h = *sample.user_header();
            let publisher = sample.header().publisher_id().value();
            let json = StateJson::new(&h, sample.payload());
            rec.record(&topics::STATE, publisher, h.seq, h.stamp_ns, &json)?;
            n += 1;
        }
        Ok(n)
    }
}

fn fixed_tap<T>(
    topic: Topic,
    service: services::PubSub<T>,
    events: services::Events,
    buffer: usize,
) -> Result<Box<dyn Tap>, CaptureError>
where
    T: core::fmt::Debug + iceoryx2::prelude::ZeroCopySend + Recordable + Visualize + 'static,
{
    let subscriber = service
        .subscriber_builder()
        .buffer_size(buffer)
        // A recording starts at the newest sample (the inputs' history is for resuming
        // estimators).
        .history_request(1)
        .create()
        .map_err(|e| ipc_err("subscriber")(&e))?;
    let listener = events
        .listener_builder()
        .create()
        .map_err(|e| ipc_err("listener")(&e))?;
    Ok(Box::new(FixedTap {
        topic,
        subscriber,
        listener,
    }))
}

fn open_taps(node: &Node<Ipc>) -> Result<Vec<Box<dyn Tap>>, CaptureError> {
    let input = qos::INPUT_QOS.buffer;
    let mut taps = vec![
        fixed_tap(
            topics::ODOMETRY,
            services::odometry_service(node)?,
            services::odometry_events(node)?,
            input,
        )?,
        fixed_tap(
            topics::GROUND_TRUTH,
            services::ground_truth_service(node)?,
            services::ground_truth_events(node)?,
            input,
        )?,
        fixed_tap(
            topics::SCAN,
            services::scan_service(node)?,
            services::scan_events(node)?,
            input,
        )?,
        fixed_tap(
            topics::ESTIMATE,
            services::estimate_service(node)?,
            services::estimate_events(node)?,
            qos::ESTIMATE_QOS.buffer,
        )?,
    ];
    let state = services::state_service(node)?;
    taps.push(Box::new(StateTap {
        subscriber: state
            .subscriber_builder()
            .buffer_size(qos::STATE_QOS.buffer)
            .create()
            .map_err(|e| ipc_err("subscriber")(&e))?,
        listener: services::state_events(node)?
            .listener_builder()
            .create()
            .map_err(|e| ipc_err("listener")(&e))?,
    }));
    Ok(taps)
}

fn drain_all(taps: &[Box<dyn Tap>], sink: &mut Sink) -> Result<usize, CaptureError> {
    let mut n = 0;
    for tap in taps {
        // Notifications collapse into counts; consume them so the fd is not ready again.
        tap.listener()
            .try_wait(|_| {})
            .map_err(|e| ipc_err("listener wait")(&e))?;
        n += tap.drain(sink)?;
    }
    Ok(n)
}

/// Record all topics of `node`'s domain into `rec` until SIGINT/SIGTERM, with the
/// visualization channels `viz` derives from them.
///
/// `poll` is the interval wakeup (history pick-up + time-based flush). `on_ready` runs once
/// the subscribers exist (tests use it to know when publishing starts to count).
pub fn run(
    node: &Node<Ipc>,
    rec: &mut Recorder,
    viz: &mut Visualizer,
    poll: Duration,
    on_ready: impl FnOnce(),
) -> Result<StopReason, CaptureError> {
    let taps = open_taps(node)?;
    let waitset = WaitSetBuilder::new()
        .create::<Ipc>()
        .map_err(|e| ipc_err("waitset")(&e))?;
    let mut guards = Vec::with_capacity(taps.len());
    for tap in &taps {
        guards.push(
            waitset
                .attach_notification(tap.listener())
                .map_err(|e| ipc_err("attach")(&e))?,
        );
    }
    let tick = waitset
        .attach_interval(poll)
        .map_err(|e| ipc_err("attach interval")(&e))?;
    let mut progress = ProgressReporter::new(node)?;
    let mut sink = Sink::new(rec, viz);
    // Poll once right away: history that is already there arrives without an event.
    drain_all(&taps, &mut sink)?;
    on_ready();
    progress.report(sink.recorder);

    let mut failure: Option<CaptureError> = None;
    let result = waitset
        .wait_and_process(|_id| {
            let step = drain_all(&taps, &mut sink)
                .and_then(|_| Ok(sink.recorder.flush_if_due()?))
                .map(|()| progress.report(sink.recorder));
            match step {
                Ok(()) => CallbackProgression::Continue,
                Err(e) => {
                    failure = Some(e);
                    CallbackProgression::Stop
                }
            }
        })
        .map_err(|e| ipc_err("waitset run")(&e))?;
    if let Some(e) = failure {
        return Err(e);
    }
    // Whatever arrived between the signal and now is still worth keeping.
    drain_all(&taps, &mut sink)?;
    drop(tick);
    drop(guards);
    match result {
        WaitSetRunResult::Interrupt => Ok(StopReason::Interrupt),
        WaitSetRunResult::TerminationRequest => Ok(StopReason::Termination),
        // Neither happens: the callback only stops on failure, handled above.
        WaitSetRunResult::StopRequest | WaitSetRunResult::AllEventsHandled => {
            Ok(StopReason::Termination)
        }
    }
}

/// Tells producers at `--rate max` how far this logger has recorded, so they wait for it
/// rather than overflow its buffers.
struct ProgressReporter {
    publisher: iceoryx2::port::publisher::Publisher<Ipc, kalmap_protocol::Progress, ()>,
    notifier: iceoryx2::port::notifier::Notifier<Ipc>,
    consumer_id: u64,
    seq: u64,
    /// (estimate stamp, messages written) of the last report.
    last_reported: Option<(u64, u64)>,
}

impl ProgressReporter {
    fn new(node: &Node<Ipc>) -> Result<Self, CaptureError> {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        Ok(Self {
            publisher: services::progress_service(node)?
                .publisher_builder()
                .create()
                .map_err(|e| ipc_err("progress publisher")(&e))?,
            notifier: services::progress_events(node)?
                .notifier_builder()
                .create()
                .map_err(|e| ipc_err("progress notifier")(&e))?,
            consumer_id: nanos ^ (u64::from(std::process::id()) << 40),
            seq: 0,
            last_reported: None,
        })
    }

    fn report(&mut self, rec: &Recorder) {
        let stamp_ns = rec.newest_stamp(topics::ESTIMATE_CHANNEL).unwrap_or(0);
        let messages_written = rec.messages_written();
        if self.last_reported == Some((stamp_ns, messages_written)) {
            // Still hand the last report (history) to producers that subscribed since.
            let _ = self.publisher.update_connections();
            return;
        }
        let progress = kalmap_protocol::Progress {
            stamp_ns,
            seq: self.seq,
            consumer_id: self.consumer_id,
            messages_written,
        };
        if self.publisher.send_copy(progress).is_ok() {
            self.seq += 1;
            self.last_reported = Some((stamp_ns, messages_written));
            let _ = self.notifier.notify();
        }
    }
}
