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
//! `records.bin`: the line `CRANE-RECORDS 1`, the number of records (u64), then each
//! record's fields in the order of [`EpisodeRecord`]'s declaration, little-endian:
//! strings as a u64 byte length and UTF-8, `f64`s by their bits, booleans as one byte,
//! the optional count as a byte (0 none, 1 some) and a u32, the outcome by its label,
//! the trace as a u64 length and per sample 8 `f32`s (time, payload xyz, tip xyz,
//! swing); the traces are kept at `f32` precision in every run
//! ([`crate::metrics::EpisodeRecord::from_summary`]), so nothing is lost.

use std::path::Path;

use crane_core::DVec3;
use crane_sim::TraceSample;

use crate::metrics::{EpisodeRecord, RecordOutcome};

/// The first line of `records.bin`.
pub const RECORDS_MAGIC: &[u8] = b"CRANE-RECORDS 1\n";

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
    pub fn parse(s: &str) -> Result<Shard, String> {
        let bad = || format!("`{s}`: a shard is I/N with 0 <= I < N, e.g. 0/3");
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

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    fn f32(&mut self, x: f32) {
        self.u32(x.to_bits());
    }
    fn bool(&mut self, b: bool) {
        self.0.push(u8::from(b));
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
}

/// The bytes of `records.bin` for `records`.
pub fn records_bytes(records: &[EpisodeRecord]) -> Vec<u8> {
    let mut w = Writer(RECORDS_MAGIC.to_vec());
    w.u64(records.len() as u64);
    for r in records {
        w.str(&r.scenario);
        w.str(&r.planner);
        w.u32(r.episode);
        w.u64(r.seed);
        for x in r.target.to_array() {
            w.f64(x);
        }
        w.str(r.outcome.label());
        w.str(&r.detail);
        w.f64(r.time_s);
        w.f64(r.time_lb_s);
        w.bool(r.success);
        w.bool(r.reached);
        w.bool(r.placed);
        for x in [r.settle_error_m, r.payload_speed_m_s, r.place_time_s] {
            w.f64(x);
        }
        w.u32(r.steps);
        for x in [
            r.path_m,
            r.max_swing_deg,
            r.rms_swing_deg,
            r.residual_swing_deg,
            r.final_error_m,
            r.min_clearance_m,
            r.plan_ms,
            r.act_us_mean,
            r.act_us_max,
        ] {
            w.f64(x);
        }
        w.u64(r.fallbacks);
        w.bool(r.envelope_exceeded_steps.is_some());
        w.u32(r.envelope_exceeded_steps.unwrap_or(0));
        w.u64(r.trace.len() as u64);
        for t in &r.trace {
            for x in [
                t.time_s,
                t.payload.x,
                t.payload.y,
                t.payload.z,
                t.tip.x,
                t.tip.y,
                t.tip.z,
                t.swing_deg,
            ] {
                w.f32(x as f32);
            }
        }
    }
    w.0
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        let end = self.at.checked_add(n).filter(|e| *e <= self.bytes.len());
        let Some(end) = end else {
            return Err(format!("truncated at byte {}", self.at));
        };
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, String> {
        let b = self.take(8)?;
        Ok(u64::from_le_bytes(b.try_into().map_err(|_| "8 bytes")?))
    }
    fn u32(&mut self) -> Result<u32, String> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes(b.try_into().map_err(|_| "4 bytes")?))
    }
    fn f64(&mut self) -> Result<f64, String> {
        self.u64().map(f64::from_bits)
    }
    fn f32(&mut self) -> Result<f64, String> {
        self.u32().map(|b| f64::from(f32::from_bits(b)))
    }
    fn bool(&mut self) -> Result<bool, String> {
        match self.take(1)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("byte {b} is not a boolean at {}", self.at - 1)),
        }
    }
    fn str(&mut self) -> Result<String, String> {
        let n = usize::try_from(self.u64()?).map_err(|_| "a string too long")?;
        let b = self.take(n)?;
        String::from_utf8(b.to_vec()).map_err(|e| e.to_string())
    }
}

/// Reads `records.bin` (`path` names it in errors).
pub fn read_records(bytes: &[u8], path: &Path) -> Result<Vec<EpisodeRecord>, String> {
    let bad = |why: String| format!("{}: {why}", path.display());
    let body = bytes
        .strip_prefix(RECORDS_MAGIC)
        .ok_or_else(|| bad("not a records file of this version".into()))?;
    let mut r = Reader { bytes: body, at: 0 };
    let n = r.u64().map_err(bad)?;
    let mut out = Vec::new();
    for _ in 0..n {
        out.push(read_one(&mut r).map_err(bad)?);
    }
    if r.at != body.len() {
        return Err(bad(format!(
            "{} bytes after the last record",
            body.len() - r.at
        )));
    }
    Ok(out)
}

fn read_one(r: &mut Reader<'_>) -> Result<EpisodeRecord, String> {
    let scenario = r.str()?;
    let planner = r.str()?;
    let episode = r.u32()?;
    let seed = r.u64()?;
    let target = DVec3::new(r.f64()?, r.f64()?, r.f64()?);
    let outcome: RecordOutcome = r.str()?.parse().map_err(|e| format!("{e}"))?;
    let detail = r.str()?;
    let time_s = r.f64()?;
    let time_lb_s = r.f64()?;
    let (success, reached, placed) = (r.bool()?, r.bool()?, r.bool()?);
    let (settle_error_m, payload_speed_m_s, place_time_s) = (r.f64()?, r.f64()?, r.f64()?);
    let steps = r.u32()?;
    let mut f = [0.0; 9];
    for x in &mut f {
        *x = r.f64()?;
    }
    let fallbacks = r.u64()?;
    let some = r.bool()?;
    let count = r.u32()?;
    let n = usize::try_from(r.u64()?).map_err(|_| "a trace too long")?;
    let mut trace = Vec::with_capacity(n.min(1 << 16));
    for _ in 0..n {
        let mut v = [0.0; 8];
        for x in &mut v {
            *x = r.f32()?;
        }
        trace.push(TraceSample {
            time_s: v[0],
            payload: DVec3::new(v[1], v[2], v[3]),
            tip: DVec3::new(v[4], v[5], v[6]),
            swing_deg: v[7],
        });
    }
    Ok(EpisodeRecord {
        scenario,
        planner,
        episode,
        seed,
        target,
        outcome,
        detail,
        time_s,
        time_lb_s,
        success,
        reached,
        placed,
        settle_error_m,
        payload_speed_m_s,
        place_time_s,
        steps,
        path_m: f[0],
        max_swing_deg: f[1],
        rms_swing_deg: f[2],
        residual_swing_deg: f[3],
        final_error_m: f[4],
        min_clearance_m: f[5],
        plan_ms: f[6],
        act_us_mean: f[7],
        act_us_max: f[8],
        fallbacks,
        envelope_exceeded_steps: some.then_some(count),
        trace,
        full: None,
    })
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
        r.time_s = f64::NAN;
        r.max_swing_deg = 1.234_567_890_123;
        r.min_clearance_m = f64::INFINITY;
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
        assert!(back[0].time_s.is_nan() && back[0].time_lb_s.is_nan());
        assert_eq!(back[0].max_swing_deg, r.max_swing_deg);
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
