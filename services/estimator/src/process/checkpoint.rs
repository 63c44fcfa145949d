//! Estimator checkpoints: the full state in one file, written atomically every K updates and on
//! shutdown, read back by an estimator started with the same `--checkpoint FILE`.
//!
//! File layout (little endian): magic `KALMAPCK`, format version (u32), layout hash (u64),
//! body length (u64), CRC-32 of the body (u32), then the body (bincode 2 of [`Body`]). The
//! layout hash changes whenever the body's encoding does, so a file from another build is
//! refused instead of misread. A file is written to `FILE.tmp`, fsynced, renamed over `FILE`,
//! and the directory fsynced: a crash leaves the old file or the new one, never half of one.
//! Loading checks everything (magic, version, layout, length, checksum, world and seed, filter
//! configuration, dimensions) before the running filter is touched.

use super::Core;
use anyhow::{Context, Result, bail};
use kalmap_ekf::{Estimator, EstimatorSnapshot};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"KALMAPCK";
const VERSION: u32 = 1;
const HEADER_LEN: usize = 8 + 4 + 8 + 8 + 4;
/// A body larger than this is not a checkpoint (2 GiB: a 16 000-landmark covariance).
const MAX_BODY: u64 = 2 << 30;

/// The process's bookkeeping around the filter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ProcessState {
    pub next_estimate_seq: u64,
    pub last_input_seq: u64,
    /// `(stamp_ns, stream, seq)` of the last input processed (stream 0 odometry, 1 scan).
    pub last_input: Option<(u64, u8, u64)>,
    /// `seq` of the last control processed: a resumed estimator compares the first control the
    /// inputs' history gives it with this to know whether it missed any.
    pub last_odometry_seq: Option<u64>,
    pub inputs_refused: u64,
    pub dropped_too_late: u64,
    pub dropped_duplicate: u64,
    pub joined_late: bool,
    /// The estimator process that wrote the file.
    pub writer_instance: u64,
    /// How many times this state has been resumed before.
    pub resumes: u64,
}

/// Everything in a checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Body {
    pub dataset: String,
    pub seed: u64,
    /// Estimates between two checkpoints (a resumed estimator skips this many seqs, so no seq
    /// its predecessor published after its last checkpoint is used twice).
    pub every: u64,
    pub process: ProcessState,
    pub estimator: EstimatorSnapshot,
}

fn encode(body: &Body) -> Result<Vec<u8>> {
    bincode::serde::encode_to_vec(body, bincode::config::standard()).context("encoding")
}

fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// Hash of the encoding of a fixed reference body: any change to the fields (added, removed,
/// retyped, reordered) or to the encoding changes it.
fn layout_hash() -> u64 {
    let ekf = kalmap_ekf::snapshot::EkfSnapshot {
        mode: kalmap_ekf::Mode::PriorSlam,
        config: kalmap_ekf::FilterConfig::default(),
        association: kalmap_ekf::AssociationConfig::default(),
        mean: vec![1.0, 2.0, 3.0, 4.0, 5.0],
        cov: vec![6.0; 25],
        ids: vec![7],
        fixed_map: vec![kalmap_ekf::snapshot::MapEntry {
            id: 8,
            position_m: [9.0, 10.0],
            cov_m2: [11.0, 12.0, 13.0, 14.0],
        }],
        counters: kalmap_ekf::Counters::default(),
        provisional: Default::default(),
        next_landmark_id: 15,
        scans_seen: 16,
        last_matched_scan: vec![(17, 18)],
        reacquire_votes: vec![(19, 20)],
        misses_in_view: vec![(32, 33)],
        seen_together: vec![(34, 35)],
        predicted_pose: Some([36.0, 37.0, 38.0]),
        first_landmarks: vec![(39, [40.0, 41.0])],
        heading_rate_radps: 42.0,
    };
    let body = Body {
        dataset: "layout".into(),
        seed: 21,
        every: 22,
        process: ProcessState {
            next_estimate_seq: 23,
            last_input_seq: 24,
            last_input: Some((25, 1, 26)),
            last_odometry_seq: Some(35),
            inputs_refused: 27,
            dropped_too_late: 28,
            dropped_duplicate: 29,
            joined_late: true,
            writer_instance: 30,
            resumes: 31,
        },
        estimator: EstimatorSnapshot {
            ekf,
            last_stamp_ns: Some(32),
            control: [33.0, 34.0],
            inputs_processed: 35,
            inputs_refused: 36,
            odometry_scale: kalmap_ekf::OdometryScale::new(kalmap_ekf::OdometryScaleConfig {
                enabled: true,
                prior_sigma: [37.0, 38.0],
                drift_sigma_per_sqrt_s: [39.0, 40.0],
            }),
        },
    };
    // Encoding a value built here cannot fail; a failure would only weaken the check.
    encode(&body).map_or(0, |b| fnv1a(&b))
}

/// The bytes of a checkpoint file.
pub fn to_bytes(body: &Body) -> Result<Vec<u8>> {
    let payload = encode(body)?;
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&VERSION.to_le_bytes());
    out.extend_from_slice(&layout_hash().to_le_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// Parses a checkpoint file's bytes; every way it can be wrong is an error naming it.
pub fn from_bytes(bytes: &[u8]) -> Result<Body> {
    if bytes.len() < HEADER_LEN || &bytes[..8] != MAGIC {
        bail!("not a kalmap estimator checkpoint (no KALMAPCK header)");
    }
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().unwrap_or([0; 4]));
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().unwrap_or([0; 8]));
    let version = u32_at(8);
    if version != VERSION {
        bail!("checkpoint format version {version}, this estimator reads version {VERSION}");
    }
    let layout = u64_at(12);
    if layout != layout_hash() {
        bail!(
            "checkpoint layout {layout:016x} differs from this build's {:016x} (written by another version)",
            layout_hash()
        );
    }
    let len = u64_at(20);
    let payload = &bytes[HEADER_LEN..];
    if len > MAX_BODY || payload.len() as u64 != len {
        bail!(
            "checkpoint truncated or padded: header says {len} bytes of state, file has {}",
            payload.len()
        );
    }
    let crc = u32_at(28);
    if crc32fast::hash(payload) != crc {
        bail!("checkpoint checksum mismatch (the file is corrupt)");
    }
    let (body, used): (Body, usize) =
        bincode::serde::decode_from_slice(payload, bincode::config::standard())
            .context("decoding the checkpoint")?;
    if used != payload.len() {
        bail!("checkpoint has {} trailing bytes", payload.len() - used);
    }
    Ok(body)
}

/// Writes `bytes` to `path` atomically: temp file, fsync, rename, fsync of the directory.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    file.write_all(bytes)
        .and_then(|()| file.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    drop(file);
    std::fs::rename(&tmp, path)
        .with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    std::fs::File::open(&dir)
        .and_then(|d| d.sync_all())
        .with_context(|| format!("syncing {}", dir.display()))?;
    Ok(())
}

/// Writes checkpoints of a running estimator.
pub struct Checkpointer {
    pub path: PathBuf,
    pub every: u64,
    dataset: String,
    seed: u64,
    updates: u64,
    pub written: u64,
    pub failed: u64,
}

impl Checkpointer {
    pub fn new(path: PathBuf, every: u64, dataset: &str, seed: u64) -> Self {
        Self {
            path,
            every: every.max(1),
            dataset: dataset.to_owned(),
            seed,
            updates: 0,
            written: 0,
            failed: 0,
        }
    }

    fn body(&self, core: &Core) -> Body {
        Body {
            dataset: self.dataset.clone(),
            seed: self.seed,
            every: self.every,
            process: ProcessState {
                next_estimate_seq: core.next_estimate_seq,
                last_input_seq: core.last_input_seq,
                last_input: core.resume.last_input,
                last_odometry_seq: core.resume.last_odometry_seq,
                inputs_refused: core.rejections.messages,
                dropped_too_late: core.reorder.dropped_too_late,
                dropped_duplicate: core.reorder.dropped_duplicate,
                joined_late: core.joined_late,
                writer_instance: core.instance,
                resumes: core.resume.resumes,
            },
            estimator: core.estimator.snapshot(),
        }
    }

    pub fn write(&mut self, core: &Core) -> Result<()> {
        let bytes = to_bytes(&self.body(core))?;
        write_atomically(&self.path, &bytes)
            .with_context(|| format!("writing the checkpoint {}", self.path.display()))?;
        self.written += 1;
        Ok(())
    }

    /// After every update (published estimate): every K-th one is checkpointed. A failed
    /// write (disk full) is reported and the estimator goes on: the previous file is intact.
    pub fn after_update(&mut self, core: &Core) {
        self.updates += 1;
        if self.updates.is_multiple_of(self.every)
            && let Err(e) = self.write(core)
        {
            self.failed += 1;
            tracing::warn!(failed = self.failed, "checkpoint not written: {e:#}");
        }
    }

    /// Loads `path` if it exists. `Ok(None)`: no file, start fresh. `Err`: a file that cannot
    /// be used, with the reason; nothing has been changed.
    pub fn load(&self, fresh: kalmap_ekf::Ekf) -> Result<Option<(Body, Estimator)>> {
        let bytes = match std::fs::read(&self.path) {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("reading {}", self.path.display())),
        };
        let body = from_bytes(&bytes)?;
        if body.dataset != self.dataset || body.seed != self.seed {
            bail!(
                "checkpoint is of {} seed {}, this estimator runs {} seed {}",
                body.dataset,
                body.seed,
                self.dataset,
                self.seed
            );
        }
        let estimator = Estimator::restore(fresh, &body.estimator)?;
        Ok(Some((body, estimator)))
    }
}

/// What a resumed estimator needs beyond the filter.
#[derive(Debug, Default, Clone)]
pub struct Resume {
    /// This process continues a checkpoint.
    pub resumed: bool,
    pub resumes: u64,
    /// The last input processed, kept current; on resume, inputs at or before it (replayed
    /// from history) are skipped.
    pub last_input: Option<(u64, u8, u64)>,
    pub skip_until: Option<(u64, u8, u64)>,
    /// `seq` of the last control processed, kept current.
    pub last_odometry_seq: Option<u64>,
    /// Controls the checkpoint's successor never got (sent while no estimator listened and
    /// already out of the inputs' history): `None` until the first new control arrives. The
    /// filter predicts across them with the control before the gap.
    pub controls_missed: Option<u64>,
}

impl Resume {
    /// Notes a control that was not in the checkpoint; the first one after a resume tells
    /// whether the inputs' history reached back to the checkpoint. Returns the number of
    /// controls missed when this is that first one.
    pub fn first_new_control(&mut self, seq: u64) -> Option<u64> {
        if !self.resumed || self.controls_missed.is_some() {
            return None;
        }
        let expected = self.last_odometry_seq.map_or(0, |s| s + 1);
        let missed = seq.saturating_sub(expected);
        self.controls_missed = Some(missed);
        Some(missed)
    }

    /// Whether an input was already processed before the checkpoint.
    pub fn already_processed(&self, stamp_ns: u64, stream: u8, seq: u64) -> bool {
        self.skip_until
            .is_some_and(|cursor| (stamp_ns, stream, seq) <= cursor)
    }
}

/// Puts a loaded checkpoint into the process state.
pub fn apply(core: &mut Core, body: Body, estimator: Estimator) {
    let p = body.process;
    core.estimator = estimator;
    // The predecessor may have published up to `every` estimates after its last checkpoint.
    core.next_estimate_seq = p.next_estimate_seq + body.every;
    core.last_input_seq = p.last_input_seq;
    core.rejections.messages = p.inputs_refused;
    core.reorder.dropped_too_late = p.dropped_too_late;
    core.reorder.dropped_duplicate = p.dropped_duplicate;
    core.joined_late = p.joined_late;
    core.initialised = true;
    if let Some(stamp) = core.estimator.last_stamp_ns() {
        core.reorder.drop_before(stamp);
    }
    core.resume = Resume {
        resumed: true,
        resumes: p.resumes + 1,
        last_input: p.last_input,
        skip_until: p.last_input,
        last_odometry_seq: p.last_odometry_seq,
        controls_missed: None,
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body() -> Body {
        let scenario = kalmap_sim::Scenario::from_spec("sim:loop").expect("builtin");
        let ekf = scenario
            .filter_for(
                kalmap_ekf::Mode::Slam,
                1,
                scenario.association_config(kalmap_ekf::AssociationMethod::Known),
                None,
                None,
            )
            .expect("filter");
        Body {
            dataset: "sim:loop".into(),
            seed: 1,
            every: 10,
            process: ProcessState {
                next_estimate_seq: 5,
                last_input_seq: 4,
                last_input: Some((100, 1, 4)),
                last_odometry_seq: Some(3),
                inputs_refused: 0,
                dropped_too_late: 0,
                dropped_duplicate: 0,
                joined_late: false,
                writer_instance: 9,
                resumes: 0,
            },
            estimator: Estimator::new(ekf).snapshot(),
        }
    }

    #[test]
    fn round_trips() {
        let b = body();
        assert_eq!(
            from_bytes(&to_bytes(&b).expect("encodes")).expect("decodes"),
            b
        );
    }

    #[test]
    fn refuses_every_kind_of_damage() {
        let good = to_bytes(&body()).expect("encodes");
        let refused = |bytes: &[u8], why: &str| {
            let e = from_bytes(bytes).expect_err("refused");
            assert!(format!("{e:#}").contains(why), "{why}: got {e:#}");
        };
        refused(&good[..10], "no KALMAPCK");
        refused(b"not a checkpoint at all, just text", "no KALMAPCK");
        let mut v = good.clone();
        v[8] = 9;
        refused(&v, "version 9");
        let mut l = good.clone();
        l[12] ^= 1;
        refused(&l, "layout");
        refused(&good[..good.len() - 1], "truncated");
        let mut flipped = good.clone();
        let last = flipped.len() - 3;
        flipped[last] ^= 0x40;
        refused(&flipped, "checksum");
    }

    #[test]
    fn writes_atomically_over_the_old_file() {
        let dir = std::env::temp_dir().join(format!("kalmap-ckpt-{}", std::process::id()));
        let path = dir.join("sub").join("e.ckpt");
        write_atomically(&path, b"first").expect("written");
        write_atomically(&path, b"second").expect("written");
        assert_eq!(std::fs::read(&path).expect("read"), b"second");
        assert!(
            !dir.join("sub").join("e.ckpt.tmp").exists(),
            "no temp file left"
        );
        let _ = std::fs::remove_dir_all(dir);
    }
}
