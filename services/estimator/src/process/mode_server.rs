//! The mode service: a request names the mode (and optionally prior or map files); the reply
//! says accepted or refused with the reason, the previous and new mode, and the `seq` of the
//! first estimate published in the new mode. Requests are served between two inputs, so no
//! input is lost across a switch.

use super::{Core, wire};
use anyhow::{Context, Result};
use iceoryx2::prelude::*;
use kalmap_ekf::LandmarkMap;
use kalmap_ekf::association::FIRST_CREATED_ID;
use kalmap_ekf::map::MapError;
use kalmap_protocol::services;
use kalmap_protocol::{Ipc, ModeReply, ModeRequest, Rejection, static_str};

pub struct ModeServer {
    server: iceoryx2::port::server::Server<Ipc, ModeRequest, (), ModeReply, ()>,
    listener: iceoryx2::port::listener::Listener<Ipc>,
    reply_notifier: iceoryx2::port::notifier::Notifier<Ipc>,
}

/// Why a request was refused: the counted reason and the words for the reply.
pub type Refusal = (Rejection, String);

/// Reads a map or prior file named in a request. Its ids must be ones a map may hold: the
/// filter numbers the landmarks it creates itself from `FIRST_CREATED_ID` up, so a file id
/// there would collide with (or later be taken for) one of those.
fn load(path: &str) -> Result<Option<LandmarkMap>, Refusal> {
    if path.is_empty() {
        return Ok(None);
    }
    let map = read(path)?;
    if let Some(l) = map.iter().find(|l| l.id >= FIRST_CREATED_ID) {
        return Err((
            Rejection::UnknownLandmarkId,
            format!(
                "{path}: landmark id {} is in the range the filter gives its own landmarks (≥ {FIRST_CREATED_ID})",
                l.id
            ),
        ));
    }
    Ok(Some(map))
}

fn read(path: &str) -> Result<LandmarkMap, Refusal> {
    LandmarkMap::load(std::path::Path::new(path)).map_err(|e| {
        let reason = match &e {
            MapError::Io { .. } => Rejection::UnreadableFile,
            MapError::NotPsd { .. } => Rejection::NonPsdCovariance,
            // The map reader names the line; a covariance failure reads like NotPsd.
            MapError::Malformed { reason, .. } if reason.contains("not positive semi-definite") => {
                Rejection::NonPsdCovariance
            }
            MapError::Malformed { .. } => Rejection::MalformedFile,
        };
        (reason, e.to_string())
    })
}

/// Applies one request; `Err` is the refusal.
pub fn apply(core: &mut Core, request: &ModeRequest) -> Result<kalmap_ekf::Mode, Refusal> {
    let mode = request
        .mode()
        .map_err(|e| (Rejection::UnknownMode, e.to_string()))?;
    let association = request
        .association()
        .map_err(|e| (Rejection::UnknownAssociation, e.to_string()))?;
    let association = wire::ekf_association(association);
    let prior = load(&static_str(&request.prior_path))?;
    let map = load(&static_str(&request.map_path))?;
    let target = wire::ekf_mode(mode);
    let config = association.map(|method| core.source.association_config(method));
    core.source
        .switch(
            core.estimator.ekf_mut(),
            target,
            map.as_ref(),
            prior.as_ref(),
        )
        .map_err(|e| (Rejection::ModeNotApplicable, format!("{e:#}")))?;
    if let Some(config) = config {
        core.estimator.ekf_mut().set_association(config);
    }
    Ok(target)
}

impl ModeServer {
    pub fn new(node: &Node<Ipc>) -> Result<Self> {
        Ok(Self {
            server: services::mode_service(node)?
                .server_builder()
                .create()
                .context("mode server")?,
            listener: services::mode_request_events(node)?
                .listener_builder()
                .create()
                .context("mode listener")?,
            reply_notifier: services::mode_reply_events(node)?
                .notifier_builder()
                .create()
                .context("mode reply notifier")?,
        })
    }

    pub fn listener(&self) -> &iceoryx2::port::listener::Listener<Ipc> {
        &self.listener
    }

    /// Answers every pending request.
    pub fn serve(&self, core: &mut Core) -> Result<()> {
        self.listener.try_wait(|_| {}).context("mode listener")?;
        let mut answered = false;
        while let Some(active) = self.server.receive().context("receiving a mode request")? {
            let request = *active.payload();
            let previous = core.estimator.ekf().mode();
            let mut reply = ModeReply {
                request_seq: request.seq,
                previous_mode: wire::mode_code(previous),
                ..ModeReply::default()
            };
            match apply(core, &request) {
                Ok(current) => {
                    reply.accepted = 1;
                    reply.new_mode = wire::mode_code(current);
                    tracing::info!(from = %previous, to = %current, first_estimate_seq = core.next_estimate_seq, "mode switched");
                }
                Err((reason, words)) => {
                    reply.new_mode = wire::mode_code(previous);
                    reply.set_reason(&format!("{reason}: {words}"));
                    core.rejections
                        .refuse(reason, "mode request", request.seq, &words);
                }
            }
            reply.first_estimate_seq = core.next_estimate_seq;
            reply.association = wire::association_code(core.estimator.ekf().association().method);
            if let Err(e) = active.send_copy(reply) {
                tracing::warn!("could not answer a mode request: {e:?}");
            }
            answered = true;
        }
        if answered {
            let _ = self.reply_notifier.notify();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A map file of its own (removed on drop).
    struct MapFile(std::path::PathBuf);

    impl Drop for MapFile {
        fn drop(&mut self) {
            let _ = std::fs::remove_file(&self.0);
        }
    }

    fn file(text: &str, name: &str) -> (MapFile, String) {
        let path = std::env::temp_dir().join(format!("kalmap-{}-{name}", std::process::id()));
        std::fs::write(&path, text).expect("write");
        let text_path = path.to_str().expect("utf-8").to_owned();
        (MapFile(path), text_path)
    }

    #[test]
    fn a_file_with_ids_in_the_filters_own_range_is_refused_with_the_reason() {
        let (_file, path) = file(
            "7 1 2 0.01 0 0.01\n1000000 3 4 0.01 0 0.01\n",
            "reserved.txt",
        );
        let (reason, words) = load(&path).expect_err("refused");
        assert_eq!(reason, Rejection::UnknownLandmarkId);
        assert!(words.contains("1000000"), "{words}");
        let (_file, path) = file("7 1 2 0.01 0 0.01\n999999 3 4 0.01 0 0.01\n", "plain.txt");
        assert_eq!(load(&path).expect("accepted").map(|m| m.len()), Some(2));
    }
}
