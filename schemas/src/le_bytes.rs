//! Little-endian byte strings of numbers, the fields' payload on the wire: serde adapters
//! for `Vec<f64>` and `Vec<u32>`. A leaf: the value types and the wire both use it.

/// `Vec<f64>` as one CBOR byte string of little-endian f64 (numpy: `frombuffer(b, '<f8')`).
pub mod f64_le_bytes {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(data: &[f64], s: S) -> Result<S::Ok, S::Error> {
        #[cfg(target_endian = "little")]
        {
            s.serialize_bytes(bytemuck::cast_slice(data))
        }
        #[cfg(not(target_endian = "little"))]
        {
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.serialize_bytes(&bytes)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        d.deserialize_byte_buf(super::LeBytes::<8, f64>(f64::from_le_bytes, "f64"))
    }
}

/// `Vec<u32>` as one CBOR byte string of little-endian u32.
pub mod u32_le_bytes {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(data: &[u32], s: S) -> Result<S::Ok, S::Error> {
        #[cfg(target_endian = "little")]
        {
            s.serialize_bytes(bytemuck::cast_slice(data))
        }
        #[cfg(not(target_endian = "little"))]
        {
            let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_le_bytes()).collect();
            s.serialize_bytes(&bytes)
        }
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u32>, D::Error> {
        d.deserialize_byte_buf(super::LeBytes::<4, u32>(u32::from_le_bytes, "u32"))
    }
}

/// Reads a byte string of little-endian numbers straight into their `Vec` (one copy). It
/// takes what `serde_bytes::ByteBuf` takes (bytes, a text, a sequence of u8), with the same
/// `expecting` text, so that the errors of a bad message stay as they were.
struct LeBytes<const N: usize, T>(fn([u8; N]) -> T, &'static str);

impl<'de, const N: usize, T> serde::de::Visitor<'de> for LeBytes<N, T> {
    type Value = Vec<T>;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("byte array")
    }

    fn visit_bytes<E: serde::de::Error>(self, bytes: &[u8]) -> Result<Vec<T>, E> {
        if !bytes.len().is_multiple_of(N) {
            return Err(E::custom(format!(
                "{} array of {} bytes is not a multiple of {N}",
                self.1,
                bytes.len()
            )));
        }
        let mut out = Vec::with_capacity(bytes.len() / N);
        // As fast as a memcpy once optimised (measured), and right on any byte order.
        out.extend(
            bytes
                .chunks_exact(N)
                .map(|c| (self.0)(<[u8; N]>::try_from(c).unwrap_or([0; N]))),
        );
        Ok(out)
    }

    fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Vec<T>, E> {
        self.visit_bytes(v.as_bytes())
    }

    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<T>, A::Error> {
        let mut bytes = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(4096));
        while let Some(b) = seq.next_element::<u8>()? {
            bytes.push(b);
        }
        self.visit_bytes(&bytes)
    }
}
