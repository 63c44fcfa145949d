//! Publishes the supervisor's process table on `kalmap/supervision`, for `kalmap status`.

use std::time::Instant;

use kalmap_protocol::{Ipc, MAX_SUPERVISED, SupervisedProcess, Supervision, services};

pub struct Reporter {
    // The node must outlive its ports; fields drop in order.
    publisher: iceoryx2::port::publisher::Publisher<Ipc, Supervision, ()>,
    _node: iceoryx2::prelude::Node<Ipc>,
    instance: u64,
    seq: u64,
    t0: Instant,
    last: Vec<SupervisedProcess>,
    last_sent: Option<Instant>,
}

impl Reporter {
    pub fn new(domain: &str) -> anyhow::Result<Self> {
        let node = kalmap_protocol::create_node(domain, "launch")?;
        let publisher = services::supervision_service(&node)?
            .publisher_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("supervision publisher: {e:?}"))?;
        let instance = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64)
            ^ (u64::from(std::process::id()) << 32);
        Ok(Self {
            publisher,
            _node: node,
            instance,
            seq: 0,
            t0: Instant::now(),
            last: Vec::new(),
            last_sent: None,
        })
    }

    /// Sends the table when it changed or a second has passed; otherwise only serves history
    /// to new subscribers.
    pub fn report(&mut self, table: Vec<SupervisedProcess>) {
        let due = self
            .last_sent
            .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0);
        if table == self.last && !due {
            use iceoryx2::port::update_connections::UpdateConnections;
            let _ = self.publisher.update_connections();
            return;
        }
        let mut msg = Supervision {
            uptime_ns: self.t0.elapsed().as_nanos() as u64,
            seq: self.seq,
            launcher_instance: self.instance,
            count: table.len().min(MAX_SUPERVISED) as u32,
            ..Supervision::default()
        };
        for (slot, p) in msg.processes.iter_mut().zip(&table) {
            *slot = *p;
        }
        if let Err(e) = self.publisher.send_copy(msg) {
            tracing::warn!("sending the process table: {e:?}");
        }
        self.seq += 1;
        self.last = table;
        self.last_sent = Some(Instant::now());
    }
}
