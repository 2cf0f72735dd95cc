//! What a run is and what it has done: its identity (everything that
//! determines the images), the set of iterations averaged so far, and one
//! record per attempted iteration. This is the header of checkpoint and
//! partial files, and the body of the JSON report.

use crate::kernel::Kernel;
use serde::{Deserialize, Serialize};

/// Everything that determines the image of iteration i. Two accumulators can
/// be combined, or a run resumed, only if their identities are equal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunIdentity {
    /// The scene path as given (informational; the hash is compared).
    pub scene: String,
    /// FNV-1a 64 hash of the scene file's bytes.
    pub scene_hash: String,
    pub backend: String,
    /// Backend configuration that changes images (e.g. the command template).
    pub backend_config: String,
    pub alpha: f64,
    /// Reference radius r1 for surfaces.
    pub radius: f64,
    /// Reference radius r1 for volumes.
    pub radius3: f64,
    pub seed: u64,
    pub photons: u64,
    /// Eye samples per pixel per iteration, when `--photons auto`'s pilot
    /// chose them ([`crate::backend::IterationSpec::eye_samples`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eye_samples: Option<u32>,
    pub kernel: Kernel,
    pub defines: Vec<(String, String)>,
    /// `--clamp V`: each iteration's pixels limited to V (biased).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clamp: Option<f64>,
}

impl RunIdentity {
    /// The first field that differs, as `(name, this, other)`.
    pub fn difference(&self, other: &RunIdentity) -> Option<(&'static str, String, String)> {
        let fields: [(&'static str, String, String); 12] = [
            (
                "scene (file contents)",
                format!("{} [{}]", self.scene, self.scene_hash),
                format!("{} [{}]", other.scene, other.scene_hash),
            ),
            ("backend", self.backend.clone(), other.backend.clone()),
            (
                "backend configuration",
                self.backend_config.clone(),
                other.backend_config.clone(),
            ),
            (
                "alpha",
                format!("{:?}", self.alpha),
                format!("{:?}", other.alpha),
            ),
            (
                "radius",
                format!("{:?}", self.radius),
                format!("{:?}", other.radius),
            ),
            (
                "volume radius",
                format!("{:?}", self.radius3),
                format!("{:?}", other.radius3),
            ),
            ("seed", self.seed.to_string(), other.seed.to_string()),
            (
                "photons",
                self.photons.to_string(),
                other.photons.to_string(),
            ),
            (
                "eye samples per pixel (--photons auto's choice)",
                format!("{:?}", self.eye_samples),
                format!("{:?}", other.eye_samples),
            ),
            ("kernel", self.kernel.to_string(), other.kernel.to_string()),
            (
                "scene parameters (-D)",
                format!("{:?}", self.defines),
                format!("{:?}", other.defines),
            ),
            (
                "--clamp",
                format!("{:?}", self.clamp),
                format!("{:?}", other.clamp),
            ),
        ];
        let same_scene = self.scene_hash == other.scene_hash;
        fields
            .into_iter()
            .enumerate()
            .find(|(k, (_, a, b))| if *k == 0 { !same_scene } else { a != b })
            .map(|(_, f)| f)
    }
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// FNV-1a 64 of a byte string, as 16 hex digits.
pub fn content_hash(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A set of iteration indices stored as sorted, disjoint, non-adjacent
/// inclusive ranges.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RangeSet(Vec<(u64, u64)>);

impl RangeSet {
    pub fn ranges(&self) -> &[(u64, u64)] {
        &self.0
    }

    pub fn len(&self) -> u64 {
        self.0.iter().map(|(a, b)| b - a + 1).sum()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn contains(&self, i: u64) -> bool {
        let k = self.0.partition_point(|&(_, b)| b < i);
        k < self.0.len() && self.0[k].0 <= i
    }

    pub fn insert(&mut self, i: u64) {
        self.insert_range(i, i);
    }

    pub fn insert_range(&mut self, lo: u64, hi: u64) {
        let mut lo = lo;
        let mut hi = hi;
        let mut out = Vec::with_capacity(self.0.len() + 1);
        let mut placed = false;
        for &(a, b) in &self.0 {
            if b.saturating_add(1) < lo {
                out.push((a, b));
            } else if hi.saturating_add(1) < a {
                if !placed {
                    out.push((lo, hi));
                    placed = true;
                }
                out.push((a, b));
            } else {
                lo = lo.min(a);
                hi = hi.max(b);
            }
        }
        if !placed {
            out.push((lo, hi));
        }
        out.sort_unstable();
        self.0 = out;
    }

    pub fn union(&mut self, other: &RangeSet) {
        for &(a, b) in &other.0 {
            self.insert_range(a, b);
        }
    }

    /// The ranges the two sets share.
    pub fn intersection(&self, other: &RangeSet) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        for &(a, b) in &self.0 {
            for &(c, d) in &other.0 {
                let (lo, hi) = (a.max(c), b.min(d));
                if lo <= hi {
                    out.push((lo, hi));
                }
            }
        }
        out
    }

    /// The ranges of `lo..=hi` not in the set.
    pub fn missing(&self, lo: u64, hi: u64) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        let mut next = lo;
        for &(a, b) in &self.0 {
            if b < next {
                continue;
            }
            if a > hi {
                break;
            }
            if a > next {
                out.push((next, a - 1));
            }
            next = b.saturating_add(1);
        }
        if next <= hi {
            out.push((next, hi));
        }
        out
    }

    /// The smallest index `>= from` not in the set.
    pub fn next_absent(&self, from: u64) -> u64 {
        let k = self.0.partition_point(|&(_, b)| b < from);
        match self.0.get(k) {
            Some(&(a, b)) if a <= from => b + 1,
            _ => from,
        }
    }
}

/// `101..200, 305` style text for ranges.
pub fn format_ranges(ranges: &[(u64, u64)]) -> String {
    ranges
        .iter()
        .map(|&(a, b)| {
            if a == b {
                a.to_string()
            } else {
                format!("{a}..{b}")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// What became of one iteration.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// Rendered, checked and added to the average.
    Averaged,
    /// The backend failed or its image was rejected; not averaged.
    Failed,
    /// Cancelled at the deadline or by an interrupt; not averaged, and
    /// rendered again by a resume.
    Dropped,
}

/// One attempted iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub index: u64,
    pub seed: u64,
    pub radius: f64,
    pub radius3: f64,
    /// Seconds the backend took.
    pub seconds: f64,
    /// Of those, the seconds the external renderer's process ran, for
    /// backends that run one (povray).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub renderer_seconds: Option<f64>,
    pub status: Status,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub reason: Option<String>,
    /// Negative channel values in the image (kept in the average).
    #[serde(default)]
    pub negative_values: u64,
    /// Pixels `--clamp` scaled down.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub clamped_pixels: u64,
    /// Photons the renderer shot and stored, from its statistics (POV-Ray).
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub photons_shot: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub photons_stored: Option<u64>,
}

/// The sums over every attempted iteration of a run: what the report and
/// the summary need, in constant space whatever the iteration count.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Tally {
    pub averaged: u64,
    pub failed: u64,
    pub dropped: u64,
    /// Negative channel values kept in the average.
    pub negative_values: u64,
    /// Pixels `--clamp` scaled down, over the averaged iterations.
    #[serde(default)]
    pub clamped_pixels: u64,
    /// Seconds the backend took, over all attempts.
    pub backend_seconds: f64,
    /// Of those, the external renderer's own seconds, if it reports them.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub renderer_seconds: Option<f64>,
    /// Why the last failed iteration failed.
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub last_failure: Option<String>,
    /// Photons shot and stored over the iterations that report them, and
    /// how many those are.
    #[serde(default)]
    pub photons_shot: u64,
    #[serde(default)]
    pub photons_stored: u64,
    #[serde(default)]
    pub photon_reports: u64,
}

impl Tally {
    pub fn attempts(&self) -> u64 {
        self.averaged + self.failed + self.dropped
    }

    pub fn add(&mut self, r: &IterationRecord) {
        match r.status {
            Status::Averaged => {
                self.averaged += 1;
                self.negative_values += r.negative_values;
                self.clamped_pixels += r.clamped_pixels;
            }
            Status::Failed => {
                self.failed += 1;
                self.last_failure.clone_from(&r.reason);
            }
            Status::Dropped => self.dropped += 1,
        }
        self.backend_seconds += r.seconds;
        if let Some(t) = r.renderer_seconds {
            *self.renderer_seconds.get_or_insert(0.0) += t;
        }
        if let (Some(shot), Some(stored)) = (r.photons_shot, r.photons_stored) {
            self.photons_shot += shot;
            self.photons_stored += stored;
            self.photon_reports += 1;
        }
    }

    pub fn merge(&mut self, o: &Tally) {
        self.averaged += o.averaged;
        self.failed += o.failed;
        self.dropped += o.dropped;
        self.negative_values += o.negative_values;
        self.backend_seconds += o.backend_seconds;
        if let Some(t) = o.renderer_seconds {
            *self.renderer_seconds.get_or_insert(0.0) += t;
        }
        if o.last_failure.is_some() {
            self.last_failure.clone_from(&o.last_failure);
        }
        self.photons_shot += o.photons_shot;
        self.photons_stored += o.photons_stored;
        self.photon_reports += o.photon_reports;
    }
}

/// Per-iteration records kept in a run state (and so in checkpoints and the
/// report): the most recent ones. `--records FILE` streams every one.
pub const RECORD_TAIL: usize = 256;

/// The header of checkpoint and partial accumulator files.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunState {
    pub identity: RunIdentity,
    /// Iterations the run was asked for (`--iterations`), if a count.
    pub run_length: Option<u64>,
    /// The indices this accumulator may contain (`--range`, or 1..=N).
    pub range: (u64, u64),
    /// Iterations averaged into the accumulator.
    pub done: RangeSet,
    /// Iterations that failed (not averaged, not retried by a resume).
    pub failed: RangeSet,
    /// The last [`RECORD_TAIL`] attempted iterations, in completion order.
    pub records: Vec<IterationRecord>,
    /// Sums over every attempted iteration.
    #[serde(default)]
    pub tally: Tally,
    /// Wall-clock seconds spent so far, over all sessions of the run.
    pub elapsed: f64,
    /// Seconds the driver itself spent (reading, checking, averaging, checkpoints).
    pub driver_seconds: f64,
    /// What `--photons auto`'s pilot measured and chose, if it ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub photon_pilot: Option<super::pilot::PhotonPilot>,
}

impl RunState {
    /// The state of run `identity` over the index `range` (`run_length`
    /// iterations, if a count) before it has rendered anything.
    pub fn new(identity: RunIdentity, run_length: Option<u64>, range: (u64, u64)) -> Self {
        RunState {
            identity,
            run_length,
            range,
            done: RangeSet::default(),
            failed: RangeSet::default(),
            records: Vec::new(),
            tally: Tally::default(),
            elapsed: 0.0,
            driver_seconds: 0.0,
            photon_pilot: None,
        }
    }

    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).expect("run state serialises")
    }

    /// Reads a run state; one written before the tally existed (with every
    /// record) gets its tally from the records, which are then trimmed.
    pub fn from_json(bytes: &[u8]) -> Result<Self, String> {
        let mut s: RunState =
            serde_json::from_slice(bytes).map_err(|e| format!("unreadable run state: {e}"))?;
        if s.tally.attempts() == 0 && !s.records.is_empty() {
            s.records.iter().for_each(|r| s.tally.add(r));
            s.trim_records();
        }
        Ok(s)
    }

    /// Counts an attempted iteration and keeps it among the recent records.
    pub fn record(&mut self, r: IterationRecord) {
        self.tally.add(&r);
        self.records.push(r);
        self.trim_records();
    }

    /// Keeps the last [`RECORD_TAIL`] records.
    pub fn trim_records(&mut self) {
        let extra = self.records.len().saturating_sub(RECORD_TAIL);
        self.records.drain(..extra);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn record(index: u64, status: Status) -> IterationRecord {
        IterationRecord {
            index,
            seed: 0,
            radius: 1.0,
            radius3: 1.0,
            seconds: 0.5,
            renderer_seconds: None,
            status,
            reason: (status == Status::Failed).then(|| format!("bad {index}")),
            negative_values: 1,
            clamped_pixels: 0,
            photons_shot: None,
            photons_stored: None,
        }
    }

    /// A run identity as an old checkpoint records it (no eye samples, no
    /// clamp).
    fn identity() -> RunIdentity {
        serde_json::from_str(
            r#"{"scene":"s","scene_hash":"0","backend":"b","backend_config":"c","alpha":0.7,"radius":1.0,"radius3":1.0,"seed":0,"photons":1,"kernel":"box","defines":[]}"#,
        )
        .unwrap()
    }

    /// Records stay bounded however many iterations run; the tally counts
    /// them all, and an old state with every record gets its tally back.
    #[test]
    fn records_are_bounded_and_tallied() {
        let id = identity();
        let mut s = RunState::new(id, None, (1, 10_000));
        for i in 1..=10_000 {
            s.record(record(
                i,
                if i % 100 == 0 {
                    Status::Failed
                } else {
                    Status::Averaged
                },
            ));
        }
        assert_eq!(s.records.len(), RECORD_TAIL);
        assert_eq!(s.records.last().unwrap().index, 10_000);
        assert_eq!(
            (s.tally.averaged, s.tally.failed, s.tally.dropped),
            (9_900, 100, 0)
        );
        assert_eq!(s.tally.negative_values, 9_900);
        assert_eq!(s.tally.backend_seconds, 5_000.0);
        assert_eq!(s.tally.last_failure.as_deref(), Some("bad 10000"));
        assert!(
            s.to_json().len() < 100_000,
            "the checkpoint header stays small"
        );
        // An old state: every record, no tally.
        let mut old = s.clone();
        old.tally = Tally::default();
        old.records = (1..=1000).map(|i| record(i, Status::Averaged)).collect();
        let back = RunState::from_json(&old.to_json()).unwrap();
        assert_eq!(back.tally.averaged, 1000);
        assert_eq!(back.records.len(), RECORD_TAIL);
    }

    /// A checkpoint gives back every float bit for bit: a resume compares
    /// the radius with the command line's and re-reports the pilot, so a
    /// value parsed one ULP off (serde_json's default parser does that to
    /// 2.3360577777777778e-7) would refuse the resume or change its report.
    #[test]
    fn floats_survive_a_checkpoint_bit_for_bit() {
        let mut id = identity();
        let hard = 2.3360577777777778e-7_f64;
        let random = (0..2000).map(|i| f64::from_bits(crate::seed::splitmix64(i)));
        for v in std::iter::once(hard)
            .chain(random)
            .filter(|v| v.is_finite())
        {
            id.radius = v;
            let mut s = RunState::new(id.clone(), None, (1, 1));
            s.elapsed = v.abs();
            let back = RunState::from_json(&s.to_json()).unwrap();
            assert_eq!(back.identity.radius.to_bits(), v.to_bits(), "{v:e}");
            assert_eq!(back.elapsed.to_bits(), v.abs().to_bits(), "{v:e}");
        }
    }

    #[test]
    fn range_set_basics() {
        let mut s = RangeSet::default();
        for i in [5, 3, 4, 10, 1, 11, 2] {
            s.insert(i);
        }
        assert_eq!(s.ranges(), &[(1, 5), (10, 11)]);
        assert_eq!(s.len(), 7);
        assert!(s.contains(4) && !s.contains(6) && s.contains(11) && !s.contains(12));
        assert_eq!(s.missing(1, 14), vec![(6, 9), (12, 14)]);
        assert_eq!(s.next_absent(1), 6);
        assert_eq!(s.next_absent(7), 7);
        assert_eq!(s.next_absent(10), 12);
        assert_eq!(format_ranges(&s.missing(1, 12)), "6..9, 12");
    }

    proptest! {
        #[test]
        fn range_set_matches_a_plain_set(xs in proptest::collection::vec(1u64..60, 0..80)) {
            let mut s = RangeSet::default();
            let mut plain = std::collections::BTreeSet::new();
            for &x in &xs { s.insert(x); plain.insert(x); }
            prop_assert_eq!(s.len() as usize, plain.len());
            for i in 0..70 { prop_assert_eq!(s.contains(i), plain.contains(&i)); }
            let missing: u64 = s.missing(1, 60).iter().map(|(a, b)| b - a + 1).sum();
            prop_assert_eq!(missing as usize, 60 - plain.len());
            for w in s.ranges().windows(2) { prop_assert!(w[0].1 + 1 < w[1].0); }
        }
    }

    #[test]
    fn identity_difference_names_the_field() {
        let a = RunIdentity {
            scene: "a.xml".into(),
            scene_hash: content_hash(b"x"),
            backend: "command".into(),
            backend_config: "r {output}".into(),
            alpha: 0.7,
            radius: 0.1,
            radius3: 0.1,
            seed: 0,
            photons: 10,
            eye_samples: None,
            kernel: Kernel::Box,
            defines: vec![],
            clamp: None,
        };
        let mut b = a.clone();
        b.scene = "elsewhere/a.xml".into();
        assert_eq!(
            a.difference(&b),
            None,
            "same contents under another path is the same scene"
        );
        b.alpha = 0.5;
        assert_eq!(a.difference(&b).unwrap().0, "alpha");
        let mut c = a.clone();
        c.scene_hash = content_hash(b"y");
        assert_eq!(a.difference(&c).unwrap().0, "scene (file contents)");
    }
}
