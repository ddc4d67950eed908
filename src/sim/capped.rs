//! Sequences read from the wire with their cap: a length prefix beyond it is refused at once,
//! decoding stops at the first element past it, and no more than the cap is preallocated, so a
//! datagram's claims never size a buffer (serde's own `Vec` preallocates up to 1 MiB on a
//! hint, and keeps decoding as many elements as the bytes allow before any validation).
//! Serialization is serde's own: the wire format does not change. (In `sim`, the lowest layer
//! that decodes bounded sequences: a race's description is one.)
//! May import: serde.

use std::fmt;
use std::marker::PhantomData;

use serde::de::{Deserialize, Deserializer, Error, SeqAccess, Visitor};

struct Capped<T, const N: usize>(PhantomData<T>);

impl<'de, T: Deserialize<'de>, const N: usize> Visitor<'de> for Capped<T, N> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "a sequence of at most {N} elements")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        if let Some(claimed) = seq.size_hint().filter(|n| *n > N) {
            return Err(A::Error::invalid_length(claimed, &self));
        }
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(N));
        while let Some(element) = seq.next_element()? {
            if out.len() == N {
                return Err(A::Error::invalid_length(N + 1, &self));
            }
            out.push(element);
        }
        Ok(out)
    }
}

/// A `Vec` of at most `N` elements (see the module).
pub fn at_most<'de, D: Deserializer<'de>, T: Deserialize<'de>, const N: usize>(d: D) -> Result<Vec<T>, D::Error> {
    d.deserialize_seq(Capped::<T, N>(PhantomData))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(serde::Serialize, serde::Deserialize, Debug, PartialEq)]
    struct Three {
        #[serde(deserialize_with = "at_most::<_, _, 3>")]
        v: Vec<u16>,
    }

    #[test]
    fn up_to_the_cap_round_trips_and_past_it_is_refused() {
        let ok = Three { v: vec![1, 2, 3] };
        let bytes = postcard::to_allocvec(&ok).unwrap();
        assert_eq!(postcard::from_bytes::<Three>(&bytes).unwrap(), ok);
        let four = postcard::to_allocvec(&(vec![1u16, 2, 3, 4],)).unwrap();
        assert!(postcard::from_bytes::<Three>(&four).is_err());
    }
}
