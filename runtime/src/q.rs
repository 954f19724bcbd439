//! The runtime's fixed-point formats, as `fixed` types where they cross the public boundary,
//! so a reader sees the format in the type: a teammate's hidden state in a [`crate::message::Message`]
//! and the policy's [`crate::policy::RecurrentState`] are [`Q15`] (Q0.15: value = bits / 2^15),
//! a dense layer's multiplier ([`crate::policy::kernels::Requant`]) is [`Q15`] too (in
//! [½, 1), with its right shift beside it).
//!
//! The inner loops stay on plain integers: [`bits`] and [`bits_mut`] view an array of `Q15` as
//! the `i16`s the kernels read (`fixed`'s types are `repr(transparent)` and `bytemuck::Pod`, so
//! this is a cast, not a copy). Serialised, a `Q15` is its `i16` bits (`fixed`'s serde
//! encodes a one-field struct, which postcard writes as the field), so no byte on the wire or
//! in a blob changed when these types came in.
pub use fixed::types::I1F15 as Q15;

/// The `i16` bits of an array of [`Q15`], in place.
pub fn bits<const N: usize>(a: &[Q15; N]) -> &[i16; N] {
    bytemuck::cast_ref(a)
}

/// The `i16` bits of an array of [`Q15`], in place, writable.
pub fn bits_mut<const N: usize>(a: &mut [Q15; N]) -> &mut [i16; N] {
    bytemuck::cast_mut(a)
}

/// An array of [`Q15`] from its `i16` bits.
pub fn from_bits<const N: usize>(a: [i16; N]) -> [Q15; N] {
    a.map(Q15::from_bits)
}
