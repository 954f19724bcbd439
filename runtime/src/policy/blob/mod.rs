//! The weight blob (`.cisw`): a fixed little-endian header, then a postcard payload of
//! borrowed byte slices, so a blob in flash is used in place (zero-copy).
//!
//! One checked door, smoltcp style: [`Weights::from_bytes`] validates everything — magic,
//! version, scheme, architecture dimensions, payload length, CRC-32, the postcard structure,
//! every tensor's shape against the architecture, every requantisation parameter, the table
//! sizes and the normalisation constants — and returns a typed [`BlobError`]. Once it returns
//! `Ok`, no accessor and no kernel reading the weights can fail or panic.
//!
//! ## Layout (format version 2)
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `b"CISW"` |
//! | 4 | 2 | format version (`2`; `1`, the paper-only format, is refused with a message to re-export) |
//! | 6 | 2 | quantisation scheme (`2`, see [`SCHEME_QK12`]; `1`, int8 queries and keys, is refused with a message to re-export) |
//! | 8 | 2 × 4 | `EGO_IN`, `HUM_IN`, `D`, `HEADS` (u16 each) |
//! | 16 | 1 × 2 | speeds, turns (u8) |
//! | 18 | 2 | table length (`257`) |
//! | 20 | 4 | payload length in bytes |
//! | 24 | 4 | CRC-32/ISO-HDLC over bytes 0..24 followed by the payload |
//! | 28 | 4 | reserved, zero |
//! | 32 | … | payload: postcard [`format::PayloadRepr`] |
//!
//! Inside the payload each tensor is a postcard byte string (varint length + raw bytes):
//! int8 weights as bytes, int32 biases and int16 multipliers little-endian, so the view reads
//! them with `from_le_bytes` and never copies.
//!
//! ## How the format evolves
//!
//! * Any change to the payload's structure (a field added, removed, reordered or retyped)
//!   bumps the **format version**; a reader accepts exactly the versions it knows and rejects
//!   the rest with [`BlobError::Version`] — postcard is not self-describing, so there is no
//!   "ignore unknown fields".
//! * A different arithmetic (e.g. int16 weights, asymmetric activations) is a new **scheme**
//!   number under the same version rules.
//! * Architecture dimensions are in the header so a blob for another network is refused before
//!   its payload is decoded. The reserved word must be zero; a future version may give it a
//!   meaning.
//! * The header is fixed-size and never postcard, so any future reader can identify any blob.
//!
//! The writer lives in [`crate::policy::export`] (feature `std`).
pub mod format;

pub use format::{
    BlobError, Weights, HEADER_LEN, MAGIC, SCHEME_QK12, SCHEME_QK8, VERSION, VERSION_PAPER_ONLY,
};
