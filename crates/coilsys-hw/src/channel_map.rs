//! Coil index <-> driver channel: real amplifiers number their outputs their own way.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A bijection between coil indices (the order of the field model) and driver channels.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "Vec<usize>", into = "Vec<usize>")]
pub struct ChannelMap {
    channel_of_coil: Vec<usize>,
    coil_of_channel: Vec<usize>,
}

/// A channel list that is not a permutation.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ChannelMapError {
    /// A channel number at or past the number of coils.
    #[error("channel {channel} of coil {coil} is out of range (n = {n})")]
    OutOfRange {
        /// The coil.
        coil: usize,
        /// Its channel.
        channel: usize,
        /// Number of coils.
        n: usize,
    },
    /// Two coils on one channel.
    #[error("channel {channel} is used twice")]
    Duplicate {
        /// The channel.
        channel: usize,
    },
}

impl ChannelMap {
    /// Coil `i` on channel `i`.
    #[must_use]
    pub fn identity(n: usize) -> Self {
        Self {
            channel_of_coil: (0..n).collect(),
            coil_of_channel: (0..n).collect(),
        }
    }

    /// Coil `i` on channel `channel_of_coil[i]`.
    ///
    /// # Errors
    /// [`ChannelMapError`] unless the list is a permutation of `0..n`.
    pub fn new(channel_of_coil: Vec<usize>) -> Result<Self, ChannelMapError> {
        let n = channel_of_coil.len();
        let mut coil_of_channel = vec![usize::MAX; n];
        for (coil, &channel) in channel_of_coil.iter().enumerate() {
            let slot = coil_of_channel
                .get_mut(channel)
                .ok_or(ChannelMapError::OutOfRange { coil, channel, n })?;
            if *slot != usize::MAX {
                return Err(ChannelMapError::Duplicate { channel });
            }
            *slot = coil;
        }
        Ok(Self {
            channel_of_coil,
            coil_of_channel,
        })
    }

    /// Number of coils (and channels).
    #[must_use]
    pub fn len(&self) -> usize {
        self.channel_of_coil.len()
    }

    /// True for an empty map.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.channel_of_coil.is_empty()
    }

    /// The channel that drives `coil`.
    #[must_use]
    pub fn channel_of(&self, coil: usize) -> Option<usize> {
        self.channel_of_coil.get(coil).copied()
    }

    /// The coil on `channel`.
    #[must_use]
    pub fn coil_of(&self, channel: usize) -> Option<usize> {
        self.coil_of_channel.get(channel).copied()
    }

    /// Reorders values given in coil order into channel order (`out[channel_of(i)] = v[i]`).
    /// Both slices must have [`Self::len`] entries; extra entries are ignored.
    pub fn coil_to_channel(&self, coil_order: &[f64], channel_order: &mut [f64]) {
        for (&ch, &v) in self.channel_of_coil.iter().zip(coil_order) {
            if let Some(slot) = channel_order.get_mut(ch) {
                *slot = v;
            }
        }
    }

    /// Reorders values given in channel order into coil order.
    pub fn channel_to_coil(&self, channel_order: &[f64], coil_order: &mut [f64]) {
        for (&coil, &v) in self.coil_of_channel.iter().zip(channel_order) {
            if let Some(slot) = coil_order.get_mut(coil) {
                *slot = v;
            }
        }
    }
}

impl TryFrom<Vec<usize>> for ChannelMap {
    type Error = ChannelMapError;
    fn try_from(v: Vec<usize>) -> Result<Self, ChannelMapError> {
        Self::new(v)
    }
}

impl From<ChannelMap> for Vec<usize> {
    fn from(m: ChannelMap) -> Self {
        m.channel_of_coil
    }
}
