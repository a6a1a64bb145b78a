//! Shards: a run split into disjoint slices of its job list, run anywhere (one per
//! Slurm array task, say), and merged into the files the whole run writes.
//!
//! A run's jobs are its (scenario, planner, episode) triples in the order of
//! `episodes.csv`: scenarios in turn, planners in turn within a scenario, episodes in
//! turn within a planner; job `j` belongs to shard `j mod N`. Every episode is a
//! function of (scenario, planner, seed, episode) alone, so a shard's episodes are the
//! same as the whole run's. A shard writes, beside its own partial tables, `records.bin`:
//! its records without loss (every number's bits, the traces the plots draw), so that
//! [`crate::bench::merge`] recomputes the summaries and redraws the plots from exactly
//! what the whole run would have held.
//!
//! `records.bin`: the line `CRANE-RECORDS 2`, then the records as one CBOR array
//! (RFC 8949), each a map of its [`EpisodeRecord`] (the fields by name, every float by
//! its bits as an unsigned integer, see `crane_core::cells`) and its trace (per sample
//! the bits of 8 `f32`s: time, payload xyz, tip xyz, swing). The traces are kept at
//! `f32` precision in every run ([`crate::metrics::EpisodeRecord::from_summary`]), so
//! nothing is lost.

use std::path::Path;

use crane_core::DVec3;
use crane_sim::TraceSample;

use crate::metrics::EpisodeRecord;

/// The first line of `records.bin`.
pub const RECORDS_MAGIC: &[u8] = b"CRANE-RECORDS 2\n";

/// A shard specification that is not `I/N` with `0 <= I < N`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{0}`: a shard is I/N with 0 <= I < N, e.g. 0/3")]
pub struct BadShard(pub String);

/// A `records.bin` that does not read back.
#[derive(Debug, thiserror::Error)]
#[error("{}: {problem}", path.display())]
pub struct RecordsError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What is wrong with it.
    pub problem: String,
}

/// Which slice of a run's job list to run: job `j` belongs to shard `j mod count`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    /// This shard, from 0.
    pub index: u32,
    /// The number of shards.
    pub count: u32,
}

impl Shard {
    /// The whole run.
    pub const WHOLE: Shard = Shard { index: 0, count: 1 };

    /// Parses `I/N` (0 <= I < N).
    pub fn parse(s: &str) -> Result<Shard, BadShard> {
        let bad = || BadShard(s.to_string());
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u32 = i.trim().parse().map_err(|_| bad())?;
        let count: u32 = n.trim().parse().map_err(|_| bad())?;
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether job `j` belongs to this shard.
    pub fn takes(&self, j: usize) -> bool {
        j % self.count as usize == self.index as usize
    }

    /// Whether this is the whole run.
    pub fn is_whole(&self) -> bool {
        self.count == 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A trace sample as its bits.
type SampleBits = [u32; 8];

fn sample_bits(t: &TraceSample) -> SampleBits {
    [
        t.time_s,
        t.payload.x,
        t.payload.y,
        t.payload.z,
        t.tip.x,
        t.tip.y,
        t.tip.z,
        t.swing_deg,
    ]
    .map(|x| (x as f32).to_bits())
}

fn sample_of(b: SampleBits) -> TraceSample {
    let v = b.map(|x| f64::from(f32::from_bits(x)));
    TraceSample {
        time_s: v[0],
        payload: DVec3::new(v[1], v[2], v[3]),
        tip: DVec3::new(v[4], v[5], v[6]),
        swing_deg: v[7],
    }
}

#[derive(serde::Serialize)]
struct Out<'a> {
    record: &'a EpisodeRecord,
    trace: Vec<SampleBits>,
}

#[derive(serde::Deserialize)]
struct In {
    record: EpisodeRecord,
    trace: Vec<SampleBits>,
}

/// The bytes of `records.bin` for `records`.
pub fn records_bytes(records: &[EpisodeRecord]) -> Vec<u8> {
    let out: Vec<Out<'_>> = records
        .iter()
        .map(|r| Out {
            record: r,
            trace: r.trace.iter().map(sample_bits).collect(),
        })
        .collect();
    let mut bytes = RECORDS_MAGIC.to_vec();
    ciborium::into_writer(&out, &mut bytes).expect("records encode into memory");
    bytes
}

/// Reads `records.bin` (`path` names it in errors).
pub fn read_records(bytes: &[u8], path: &Path) -> Result<Vec<EpisodeRecord>, RecordsError> {
    let bad = |problem: String| RecordsError {
        path: path.to_path_buf(),
        problem,
    };
    let mut body = bytes
        .strip_prefix(RECORDS_MAGIC)
        .ok_or_else(|| bad("not a records file of this version".into()))?;
    let read: Vec<In> = ciborium::from_reader(&mut body).map_err(|e| bad(e.to_string()))?;
    if !body.is_empty() {
        return Err(bad(format!("{} bytes after the last record", body.len())));
    }
    Ok(read
        .into_iter()
        .map(|i| EpisodeRecord {
            trace: i.trace.into_iter().map(sample_of).collect(),
            ..i.record
        })
        .collect())
}

/// A trace sample at the precision every run keeps (`f32`).
pub fn at_f32(t: TraceSample) -> TraceSample {
    let r = |x: f64| f64::from(x as f32);
    let v = |p: DVec3| DVec3::new(r(p.x), r(p.y), r(p.z));
    TraceSample {
        time_s: r(t.time_s),
        payload: v(t.payload),
        tip: v(t.tip),
        swing_deg: r(t.swing_deg),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metrics::RecordOutcome;

    #[test]
    fn shards_split_the_jobs_disjointly() {
        let s = Shard::parse("1/3").unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        let mine: Vec<usize> = (0..10).filter(|j| s.takes(*j)).collect();
        assert_eq!(mine, [1, 4, 7]);
        for bad in ["3/3", "1", "a/3", "0/0", "-1/3"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        assert!(Shard::WHOLE.takes(7));
    }

    #[test]
    fn records_read_back_bit_for_bit() {
        let mut r = EpisodeRecord::error(
            (
                "loading_free[rope.length_m=3.5]",
                "rrt-mpc",
                3,
                77,
                DVec3::new(1.0, -2.5, 0.4),
            ),
            "plan failed: no path, \"quoted\"".into(),
        );
        r.metrics.time_s = f64::NAN;
        r.metrics.max_swing_deg = 1.234_567_890_123;
        r.metrics.min_clearance_m = f64::INFINITY;
        r.envelope_exceeded_steps = Some(4);
        r.trace = (0..5)
            .map(|k| {
                at_f32(TraceSample {
                    time_s: 0.1 * f64::from(k),
                    payload: DVec3::new(0.3, f64::from(k), 1.7),
                    tip: DVec3::new(-1.0, 2.0, 5.5),
                    swing_deg: 0.01 * f64::from(k),
                })
            })
            .collect();
        let mut other = r.clone();
        other.envelope_exceeded_steps = None;
        other.trace.clear();
        other.outcome = RecordOutcome::Reached;
        let bytes = records_bytes(&[r.clone(), other.clone()]);
        let back = read_records(&bytes, Path::new("records.bin")).unwrap();
        assert_eq!(back.len(), 2);
        // NaN is not equal to itself: compare the bits, through the encoding.
        assert_eq!(records_bytes(&back), bytes);
        assert!(back[0].metrics.time_s.is_nan() && back[0].time_lb_s.is_nan());
        assert_eq!(back[0].metrics.max_swing_deg, r.metrics.max_swing_deg);
        assert_eq!(back[0].metrics.min_clearance_m, f64::INFINITY);
        assert_eq!(back[0].trace, r.trace);
        assert_eq!(back[0].detail, r.detail);
        assert_eq!(back[0].envelope_exceeded_steps, Some(4));
        assert_eq!(back[1].envelope_exceeded_steps, None);
        assert_eq!(back[1].outcome, RecordOutcome::Reached);
        assert!(back[1].trace.is_empty());
        // A truncated or foreign file is refused.
        assert!(read_records(&bytes[..bytes.len() - 3], Path::new("x")).is_err());
        assert!(read_records(b"hello", Path::new("x")).is_err());
    }
}
