//! The messages control units exchange that more than one module speaks: the semi-decentralized game's
//! [`GainMessage`] is carried in a [`Share`](crate::Share) (controller), produced and consumed by the
//! gain-exchange protocol ([`crate::game::exchange`], which re-exports it) and framed by [`crate::link`].
//! Keeping it here lets the controller interface name it without depending on the game schemes.

use auv_plant::VehicleId;
use serde::{Deserialize, Serialize};

/// Bytes of a message besides its numbers (sender, round, flags, lengths) in the size estimate.
pub const HEADER_BYTES: usize = 16;

/// What an agent tells its neighbours each round.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GainMessage {
    /// Sender j.
    pub from: VehicleId,
    /// Sender's round counter.
    pub round: u64,
    /// N̄_j, the blocks K_j acts on (sender first).
    pub neighbourhood: Vec<VehicleId>,
    /// K_j, 3 × 6|N̄_j|, column-major.
    pub gain: Vec<f64>,
    /// Sender's Γ̂_j (it enters B_ij Γ̂_j of the receiver's model).
    pub gamma_hat: [f64; 3],
    /// The sender's last round changed its gain by less than the tolerance.
    pub settled: bool,
}

impl GainMessage {
    /// Encoded size estimate: 8 bytes per f64 and per id slot, plus the header.
    pub fn encoded_size(&self) -> usize {
        HEADER_BYTES + 8 * (self.gain.len() + self.gamma_hat.len() + self.neighbourhood.len())
    }
}
