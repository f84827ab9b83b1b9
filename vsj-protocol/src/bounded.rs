//! Deserializing a message's vectors without trusting the length their encoding claims.
//!
//! serde's own `Vec` preallocates up to 1 MiB from the length a sequence claims. A bincode
//! payload of 30 bytes that claims a vector of 2^40 entries thus had every decode allocate a
//! megabyte before it failed at the payload's end: memory that a bad request makes the service
//! take, and most of the `wire_bincode` fuzzer's time under the address sanitizer
//! (docs/fuzzing.md). These fields preallocate at most [`PREALLOC`] entries and grow as the
//! entries actually come.

use serde::de::{Deserialize, Deserializer, SeqAccess, Visitor};
use std::fmt;
use std::marker::PhantomData;

/// Entries preallocated at most: more than any manipulator's joints.
pub const PREALLOC: usize = 64;

/// A field that deserializes through [`field`]: vectors bounded, everything else as usual.
pub trait BoundedField<'de>: Sized {
    /// Deserializes the field.
    fn deserialize_bounded<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error>;
}

impl<'de> BoundedField<'de> for f64 {
    fn deserialize_bounded<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        f64::deserialize(deserializer)
    }
}

impl<'de, T: Deserialize<'de>> BoundedField<'de> for Vec<T> {
    fn deserialize_bounded<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Entries<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for Entries<T> {
            type Value = Vec<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a sequence")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
                let mut entries = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(PREALLOC));
                while let Some(entry) = seq.next_element()? {
                    entries.push(entry);
                }
                Ok(entries)
            }
        }
        deserializer.deserialize_seq(Entries(PhantomData))
    }
}

/// `#[serde(deserialize_with = "crate::bounded::field")]`.
pub fn field<'de, D: Deserializer<'de>, T: BoundedField<'de>>(
    deserializer: D,
) -> Result<T, D::Error> {
    T::deserialize_bounded(deserializer)
}

#[cfg(test)]
mod tests {
    use crate::codec::{decode, Encoding};
    use crate::StepReply;

    #[test]
    fn a_vector_that_claims_more_entries_than_the_payload_holds_is_refused_without_preallocating() {
        // version, seq, then tau_d claiming 2^40 entries and ending at once
        let mut payload = vec![];
        payload.extend_from_slice(&1u32.to_le_bytes());
        payload.extend_from_slice(&0u64.to_le_bytes());
        payload.extend_from_slice(&(1u64 << 40).to_le_bytes());
        let e = decode::<StepReply>(&payload, Encoding::Bincode).unwrap_err();
        assert_eq!(e.code.as_str(), "decode", "{e:?}");
        // JSON vectors decode as before, and so do their errors
        let ok: Result<StepReply, _> = decode(
            br#"{"version":1,"seq":0,"tau_d":[1.0],"brake":[false],"tau_r":[0.0],"k_cmd":[3000.0],"k_desired":[3000.0],"theta_r_desired":[0.0],"stats":null}"#,
            Encoding::Json,
        );
        assert_eq!(ok.unwrap().tau_d, vec![1.0]);
        let bad =
            decode::<StepReply>(br#"{"version":1,"seq":0,"tau_d":3}"#, Encoding::Json).unwrap_err();
        assert!(bad.message.contains("expected a sequence"), "{bad:?}");
    }
}
