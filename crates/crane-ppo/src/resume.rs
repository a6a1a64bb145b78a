//! What a checkpoint holds beyond the networks so that a run resumed from it continues
//! exactly as the uninterrupted run does ([`RunState`]): every random generator's
//! position, the statistics window, the curriculum's window and history, and, for each
//! environment, how its episode in flight began and the actions taken in it since.
//!
//! The simulation's state is not serialised: an episode is a function of its reset seed,
//! the curriculum stage it was reset under and the actions applied since, so a resumed
//! run rebuilds each episode in flight by resetting its environment the same way and
//! replaying the actions, and checks the observation it arrives at against the saved one,
//! bit for bit (a checkpoint from another build of the simulation is refused there rather
//! than continued differently). Replaying is cheap: at most one episode (400 steps) per
//! environment.
//!
//! Floating-point values that must come back bit for bit are kept as hexadecimal strings
//! of their little-endian bytes (TOML has no unsigned 64-bit integers and no guarantee of
//! exact float text).

use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::error::PpoError;
use crate::stages::StageRecord;

/// A ChaCha8 generator's position: key, stream and word position.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RngState {
    /// The 32-byte key, hexadecimal.
    pub seed: String,
    /// The stream.
    pub stream: String,
    /// The position in the stream, in 32-bit words, decimal.
    pub word_pos: String,
}

impl RngState {
    /// The position of `rng`.
    pub fn of(rng: &ChaCha8Rng) -> RngState {
        RngState {
            seed: hex(&rng.get_seed()),
            stream: rng.get_stream().to_string(),
            word_pos: rng.get_word_pos().to_string(),
        }
    }

    /// A generator at this position.
    pub fn rng(&self) -> Result<ChaCha8Rng, PpoError> {
        use rand::SeedableRng;
        let bytes = unhex(&self.seed)?;
        let seed: [u8; 32] = bytes
            .try_into()
            .map_err(|_| bad("a generator key is not 32 bytes"))?;
        let stream: u64 = self
            .stream
            .parse()
            .map_err(|_| bad("a generator stream is not a number"))?;
        let pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| bad("a generator position is not a number"))?;
        let mut rng = ChaCha8Rng::from_seed(seed);
        rng.set_stream(stream);
        rng.set_word_pos(pos);
        Ok(rng)
    }
}

/// One environment's episode in flight and its generators.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlotState {
    /// The seed the episode was reset with.
    pub reset_seed: String,
    /// The curriculum stage in force when it was reset (none: reset when the run was
    /// built, before any stage was applied).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reset_stage: Option<u32>,
    /// The actions applied since, as the environment received them (f32, hexadecimal).
    pub actions: String,
    /// The observation after them (f32, hexadecimal), to check the replay against.
    pub obs: String,
    /// The episode's return so far (f64 bits, hexadecimal).
    pub ep_return: String,
    /// Its steps so far.
    pub ep_len: u32,
    /// The generator of the environment's episode seeds.
    pub seeds: RngState,
    /// The generator of its action noise.
    pub noise: RngState,
}

/// A finished episode in the statistics window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WindowEpisode {
    /// The return (f64 bits, hexadecimal).
    pub ret: String,
    /// The steps.
    pub len: u32,
    /// Whether it succeeded.
    pub success: bool,
}

/// What a run's future depends on beyond the networks, the normalisers and the progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunState {
    /// The environments, in order.
    pub slots: Vec<SlotState>,
    /// The minibatch shuffling generator.
    pub shuffle: RngState,
    /// The last finished episodes (the statistics window), oldest first.
    pub recent: Vec<WindowEpisode>,
    /// The curriculum: successes of the current stage's latest episodes, oldest first.
    #[serde(default)]
    pub stage_window: Vec<bool>,
    /// The step at which the current stage began.
    #[serde(default)]
    pub stage_start: u64,
    /// The stages begun so far.
    #[serde(default)]
    pub stages: Vec<StageRecord>,
}

fn bad(problem: &str) -> PpoError {
    PpoError::Codec {
        part: "run state",
        message: problem.to_string(),
    }
}

/// Lower-case hexadecimal of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// The bytes of a hexadecimal string.
pub fn unhex(s: &str) -> Result<Vec<u8>, PpoError> {
    if !s.len().is_multiple_of(2) {
        return Err(bad("odd-length hexadecimal"));
    }
    (0..s.len())
        .step_by(2)
        .map(|i| {
            s.get(i..i + 2)
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| bad("not hexadecimal"))
        })
        .collect()
}

/// `xs` as hexadecimal little-endian bytes.
pub fn hex_f32(xs: &[f32]) -> String {
    let bytes: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
    hex(&bytes)
}

/// The f32 values of [`hex_f32`]'s text.
pub fn unhex_f32(s: &str) -> Result<Vec<f32>, PpoError> {
    let b = unhex(s)?;
    if !b.len().is_multiple_of(4) {
        return Err(bad("f32 data is not a whole number of values"));
    }
    Ok(b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect())
}

/// `x`'s bits as hexadecimal.
pub fn hex_f64(x: f64) -> String {
    format!("{:016x}", x.to_bits())
}

/// The f64 of [`hex_f64`]'s text.
pub fn unhex_f64(s: &str) -> Result<f64, PpoError> {
    u64::from_str_radix(s, 16)
        .map(f64::from_bits)
        .map_err(|_| bad("not an f64 in hexadecimal"))
}

/// `x` as hexadecimal.
pub fn hex_u64(x: u64) -> String {
    format!("{x:016x}")
}

/// The u64 of [`hex_u64`]'s text.
pub fn unhex_u64(s: &str) -> Result<u64, PpoError> {
    u64::from_str_radix(s, 16).map_err(|_| bad("not a u64 in hexadecimal"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    #[test]
    fn a_generator_comes_back_where_it_was() {
        let mut a = ChaCha8Rng::seed_from_u64(7);
        a.set_stream(1_000_003);
        for _ in 0..37 {
            let _: u64 = a.random();
        }
        let _: u32 = a.random();
        let mut b = RngState::of(&a).rng().expect("state");
        let xs: Vec<u64> = (0..10).map(|_| a.random()).collect();
        let ys: Vec<u64> = (0..10).map(|_| b.random()).collect();
        assert_eq!(xs, ys);
    }

    #[test]
    fn values_round_trip_bit_for_bit() {
        let xs = [0.1f32, -0.0, f32::MIN_POSITIVE, 1e-40, 3.5];
        let back = unhex_f32(&hex_f32(&xs)).expect("f32");
        assert_eq!(
            xs.map(f32::to_bits).to_vec(),
            back.iter().map(|x| x.to_bits()).collect::<Vec<_>>()
        );
        for x in [0.1f64, -123.456e-300, f64::MAX] {
            assert_eq!(unhex_f64(&hex_f64(x)).expect("f64").to_bits(), x.to_bits());
        }
        assert_eq!(unhex_u64(&hex_u64(u64::MAX)).expect("u64"), u64::MAX);
        assert!(unhex("abc").is_err() && unhex("zz").is_err());
    }
}
