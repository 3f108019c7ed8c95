//! The receiver's verdict on one arrival: range and outage (known at expansion), half-duplex, then either
//! the physical layer (acquisition, SINR per chunk, PER) or the destructive-collision rule, then the
//! statistical loss draws.

use super::super::physics::{Interferer, Verdict, sinr};
use super::super::rng::{Purpose, uniform};
use super::super::stats::{DropReason, Signal};
use super::{AcousticChannel, Arrival};

impl AcousticChannel {
    /// Why the arrival at receiver `d` is lost (`None`: delivered), and what the physical layer heard.
    pub(super) fn judge(&self, d: usize, a: &Arrival) -> (Option<DropReason>, Option<Signal>) {
        if let Some(f) = a.fate {
            return (Some(f), None);
        }
        let r = &self.rx[d];
        let overlaps = |s: f64, e: f64| s < a.end && a.start < e;
        if r.transmitting.iter().any(|&(s, e)| overlaps(s, e)) {
            return (Some(DropReason::HalfDuplex), None);
        }
        let others = r.sounds.iter().filter(|&&(s, e, src, p, _)| (src, p) != (a.src, a.packet) && overlaps(s, e));
        let loss = a.lost.then_some(DropReason::Loss);
        let Some(phys) = self.profile.physical() else {
            return (if others.count() > 0 { Some(DropReason::Collision) } else { loss }, None);
        };
        let interferers: Vec<Interferer> =
            others.map(|&(start, end, _, _, power)| Interferer { start, end, power }).collect();
        let chunks = sinr::chunks(a.start, a.end, &interferers);
        let rx = phys.receive(a.level_db, self.noise_db, &chunks, self.profile.frame_bits(a.len));
        let (src, dst) = (self.nodes[a.src].get(), self.nodes[d].get());
        let u = uniform(self.seed, Purpose::Physics, src, dst, a.packet);
        let reason = match rx.verdict(phys.acquisition_db, u) {
            Verdict::Received => loss,
            Verdict::Undetected => Some(DropReason::Undetected),
            Verdict::Snr => Some(DropReason::Snr),
            Verdict::Interference => Some(DropReason::Interference),
        };
        (reason, Some(Signal { level_db: rx.level_db, sinr_db: rx.sinr_db }))
    }
}
