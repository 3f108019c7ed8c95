//! SINR over a packet: every overlapping arrival at the receiver counts as extra noise.
//!
//! **Per chunk**, not the minimum: the packet's interval is cut at every start and end of an overlapping
//! arrival, and each chunk has its own SINR; the packet survives with Π (1 − BER_i)^(bits_i) (bits_i the
//! chunk's share of the packet's bits), or Π (1 − PER(SINR_i))^(w_i) with a PER table (w_i the chunk's
//! share of the airtime). The minimum over the overlap would charge a brief overlap with a weak neighbour
//! as if it covered the whole packet; per chunk it costs what it covers (DESERT's `uwphysical` does the
//! same). Acquisition looks at the first chunk only (the preamble): a packet is detected when the SINR at
//! its start reaches the threshold, and an interferer that begins later degrades its bits, not its lock.

/// An arrival that overlaps the one being decoded, at the receiver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interferer {
    /// Start at the receiver [s].
    pub start: f64,
    /// End at the receiver [s].
    pub end: f64,
    /// Received power (linear, re 1 µPa²).
    pub power: f64,
}

/// One piece of a packet with constant interference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Chunk {
    /// Share of the packet's airtime, in (0, 1].
    pub weight: f64,
    /// Interference power during the chunk (linear, re 1 µPa²).
    pub interference: f64,
}

/// The chunks of `[start, end]` with the summed power of the interferers present in each, in time order.
/// A packet of zero duration is one chunk with every interferer that overlaps it.
pub fn chunks(start: f64, end: f64, interferers: &[Interferer]) -> Vec<Chunk> {
    if end <= start {
        let i = interferers.iter().filter(|x| x.start < end && start < x.end).map(|x| x.power).sum();
        return vec![Chunk { weight: 1.0, interference: i }];
    }
    let mut cuts: Vec<f64> = vec![start, end];
    for x in interferers {
        cuts.extend([x.start, x.end].into_iter().filter(|&t| start < t && t < end));
    }
    cuts.sort_by(f64::total_cmp);
    cuts.dedup();
    let span = end - start;
    cuts.windows(2)
        .map(|w| {
            let mid = 0.5 * (w[0] + w[1]);
            let i = interferers.iter().filter(|x| x.start < mid && mid < x.end).map(|x| x.power).sum();
            Chunk { weight: (w[1] - w[0]) / span, interference: i }
        })
        .collect()
}
