//! The messages cells send each other over the grid's server link. Each is one frame on the
//! sender's ordered link stream; nothing waits for a reply on the wire, every answer is a
//! message of its own, so a link carries the transfer protocol of [`super::transfer`] and
//! nothing else.

use serde::{Deserialize, Serialize};
use swell_shared::net::validate::{Validate, ValidationError, MAX_STRING_BYTES};

use super::ids::TransferId;
use super::record::ShipRecord;

/// A message between cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum LinkMessage {
    /// Take this ship: persist it as owned at `record.epoch`, then answer [`Self::Accepted`].
    Offer {
        /// The transfer.
        transfer: TransferId,
        /// The ship, exactly as the source last stepped it.
        record: Box<ShipRecord>,
        /// Every transfer of the sender below this sequence number is resolved at the sender.
        resolved_below: u64,
    },
    /// How did `transfer` end with you? (The source lost the answer to its offer.)
    Resolve {
        /// The transfer.
        transfer: TransferId,
        /// As in [`Self::Offer`].
        resolved_below: u64,
    },
    /// The ship is persisted here as owned.
    Accepted {
        /// The transfer.
        transfer: TransferId,
    },
    /// Not taken; the source keeps the ship.
    Refused {
        /// The transfer.
        transfer: TransferId,
        /// Why (at most 256 bytes).
        reason: String,
    },
    /// The answer to a resolve query: `held` if the transfer was accepted here; if not, it is
    /// aborted here for good (committed before this answer left).
    Resolved {
        /// The transfer.
        transfer: TransferId,
        /// Whether this cell accepted it.
        held: bool,
    },
}

impl LinkMessage {
    /// The transfer the message is about.
    pub fn transfer(&self) -> TransferId {
        match self {
            LinkMessage::Offer { transfer, .. }
            | LinkMessage::Resolve { transfer, .. }
            | LinkMessage::Accepted { transfer }
            | LinkMessage::Refused { transfer, .. }
            | LinkMessage::Resolved { transfer, .. } => *transfer,
        }
    }
}

impl Validate for LinkMessage {
    fn validate(&self) -> Result<(), ValidationError> {
        match self {
            LinkMessage::Offer { record, .. } => record
                .validate()
                .map_err(|reason| ValidationError::NonFinite { field: format!("LinkMessage.Offer.record: {reason}") }),
            LinkMessage::Refused { reason, .. } if reason.len() > MAX_STRING_BYTES => {
                Err(ValidationError::StringTooLong {
                    field: "LinkMessage.Refused.reason".into(),
                    len: reason.len(),
                    max: MAX_STRING_BYTES,
                })
            }
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::core::record::tests::record;

    /// A neighbour's message is checked before the core acts on it: an offer of a damaged
    /// record and a refusal whose reason is past the string limit are refused, each naming
    /// its field; the limit itself passes, and so does every other message.
    #[test]
    fn a_damaged_offer_and_an_overlong_refusal_are_invalid() {
        let transfer = TransferId::new(1, 5);
        let offer = |record| LinkMessage::Offer { transfer, record: Box::new(record), resolved_below: 0 };
        assert_eq!(offer(record()).validate(), Ok(()));
        let mut damaged = record();
        damaged.sea_height_m = f64::NAN;
        match offer(damaged).validate() {
            Err(ValidationError::NonFinite { field }) => {
                assert!(field.starts_with("LinkMessage.Offer.record: "), "{field}")
            }
            other => panic!("a NaN sea height passed: {other:?}"),
        }
        let refused = |n: usize| LinkMessage::Refused { transfer, reason: "x".repeat(n) };
        assert_eq!(refused(MAX_STRING_BYTES).validate(), Ok(()), "a reason at the limit");
        assert_eq!(
            refused(MAX_STRING_BYTES + 1).validate(),
            Err(ValidationError::StringTooLong {
                field: "LinkMessage.Refused.reason".into(),
                len: MAX_STRING_BYTES + 1,
                max: MAX_STRING_BYTES,
            })
        );
        for m in [
            LinkMessage::Resolve { transfer, resolved_below: 3 },
            LinkMessage::Accepted { transfer },
            LinkMessage::Resolved { transfer, held: true },
        ] {
            assert_eq!(m.validate(), Ok(()), "{m:?}");
        }
    }
}
