//! Header, payload representation and the one checked constructor.
use super::super::arch::{
    Obs, Tensor, D, EGO_IN, GATES, GRU_IN, HEADS, HUM_IN, N_SPEEDS, N_TENSORS, N_TURNS, TABLE_LEN,
};
use super::super::features::Norm;
use super::super::kernels::{QLinear, Requant, Table};
use core::fmt;
use serde::{Deserialize, Serialize};

/// First four bytes of every blob.
pub const MAGIC: [u8; 4] = *b"CISW";
/// The payload layout this crate reads and writes. Version 2: the observation mode ([`Obs`])
/// and the age scale in [`Norm`], human tokens of [`HUM_IN`] = 10 features.
pub const VERSION: u16 = 2;
/// The format before belief-conditioned observation (6 per-detection features, no mode):
/// refused with [`BlobError::Version`], whose message says to re-export.
pub const VERSION_PAPER_ONLY: u16 = 1;
/// Scheme 2: int8 symmetric weights with per-row scales, int16 activations (int8 for inputs,
/// 12-bit in i16 for attention queries and keys, Q0.15 for recurrent state), int32
/// accumulators and biases, Q15 multiplier + shift requantisation, Q3.12 gate
/// pre-activations, 257-entry Q0.15 activation tables.
pub const SCHEME_QK12: u16 = 2;
/// Scheme 1: as scheme 2 with int8 attention queries and keys (the same payload layout, other
/// scales): refused with [`BlobError::Scheme`], whose message says to re-export.
pub const SCHEME_QK8: u16 = 1;
/// Header length in bytes.
pub const HEADER_LEN: usize = 32;

/// The CRC the header carries (CRC-32/ISO-HDLC, as zlib and PNG).
pub const CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Why a blob was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlobError {
    /// Shorter than the header.
    TooShort,
    /// The first four bytes are not `CISW`.
    Magic,
    /// A format version this reader does not know.
    Version(u16),
    /// A quantisation scheme this reader does not know.
    Scheme(u16),
    /// The header's architecture dimensions differ from this build's (the field is named).
    Arch(&'static str),
    /// The reserved header word is not zero.
    Reserved,
    /// The header's payload length differs from the bytes that follow it.
    PayloadLength {
        /// From the header.
        header: u32,
        /// Actually present.
        actual: usize,
    },
    /// The CRC does not match.
    Checksum {
        /// From the header.
        header: u32,
        /// Computed.
        computed: u32,
    },
    /// The payload is not a valid postcard encoding of the payload structure.
    Decode,
    /// Bytes left over after the payload structure.
    TrailingBytes,
    /// A tensor's shape or a requantisation parameter is wrong (the tensor is named).
    Tensor(&'static str),
    /// An activation table has the wrong length (the table is named).
    Table(&'static str),
    /// A normalisation constant or diagnostic scale is not finite and positive.
    Norm,
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::TooShort => write!(f, "blob is shorter than its {HEADER_LEN}-byte header"),
            Self::Magic => write!(f, "not a cisense weight blob (bad magic)"),
            Self::Version(VERSION_PAPER_ONLY) => write!(
                f,
                "blob format version {VERSION_PAPER_ONLY} predates belief-conditioned \
                 observation (reader knows {VERSION}): re-export it from its checkpoint"
            ),
            Self::Version(v) => write!(
                f,
                "unsupported blob format version {v} (reader knows {VERSION})"
            ),
            Self::Scheme(SCHEME_QK8) => write!(
                f,
                "quantisation scheme {SCHEME_QK8} has int8 attention queries and keys (reader \
                 knows {SCHEME_QK12}: 12-bit): re-export it from its checkpoint"
            ),
            Self::Scheme(s) => write!(f, "unsupported quantisation scheme {s}"),
            Self::Arch(n) => write!(f, "blob architecture differs from this build: `{n}`"),
            Self::Reserved => write!(f, "reserved header word is not zero"),
            Self::PayloadLength { header, actual } => {
                write!(f, "header says {header} payload bytes, {actual} present")
            }
            Self::Checksum { header, computed } => {
                write!(
                    f,
                    "CRC-32 mismatch: header {header:#010x}, computed {computed:#010x}"
                )
            }
            Self::Decode => write!(f, "payload does not decode"),
            Self::TrailingBytes => write!(f, "payload has trailing bytes"),
            Self::Tensor(n) => write!(f, "tensor `{n}` has a wrong shape or requantisation"),
            Self::Table(n) => write!(f, "table `{n}` has the wrong length"),
            Self::Norm => write!(
                f,
                "a normalisation constant or scale is not finite and positive"
            ),
        }
    }
}

/// One dense layer as stored (all byte strings, little-endian).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinearRepr<'a> {
    /// Output width.
    pub rows: u16,
    /// Input width.
    pub cols: u16,
    /// int8 weights, row-major.
    pub w: &'a [u8],
    /// i32 LE biases.
    pub bias: &'a [u8],
    /// i16 LE multipliers.
    pub mult: &'a [u8],
    /// u8 shifts.
    pub shift: &'a [u8],
}

/// One attention block as stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct AttnRepr<'a> {
    /// Query projection.
    #[serde(borrow)]
    pub q: LinearRepr<'a>,
    /// Key projection.
    #[serde(borrow)]
    pub k: LinearRepr<'a>,
    /// Value projection.
    #[serde(borrow)]
    pub v: LinearRepr<'a>,
    /// Output projection.
    #[serde(borrow)]
    pub o: LinearRepr<'a>,
    /// q·k accumulator → Q.12 score (folds 1/√HEAD_DIM).
    pub score: Requant,
}

/// One GRU as stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GruRepr<'a> {
    /// Input rows → Q3.12 gates.
    #[serde(borrow)]
    pub ih: LinearRepr<'a>,
    /// Hidden rows → Q3.12 gates.
    #[serde(borrow)]
    pub hh: LinearRepr<'a>,
}

/// The payload, field by field, in postcard order (format version 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PayloadRepr<'a> {
    /// Which human tokens the network reads.
    pub obs: Obs,
    /// Feature normalisation.
    pub norm: Norm,
    /// Diagnostic real scale of each [`Tensor`] (never read on the inference path).
    pub scales: [f32; N_TENSORS],
    /// Ego MLP.
    #[serde(borrow)]
    pub ego: [LinearRepr<'a>; 2],
    /// Human MLP.
    #[serde(borrow)]
    pub human: [LinearRepr<'a>; 2],
    /// int16 LE dummy token at the token scale.
    pub dummy: &'a [u8],
    /// Cross-attention.
    #[serde(borrow)]
    pub cross: AttnRepr<'a>,
    /// Ego GRU.
    #[serde(borrow)]
    pub gru_ego: GruRepr<'a>,
    /// h_ego (Q0.15) → int8 at the GRU_int input scale.
    pub h_to_x2: Requant,
    /// Team attention.
    #[serde(borrow)]
    pub team: AttnRepr<'a>,
    /// Interaction GRU.
    #[serde(borrow)]
    pub gru_int: GruRepr<'a>,
    /// Speed head (→ Q.12 logits).
    #[serde(borrow)]
    pub head_speed: LinearRepr<'a>,
    /// Turn head (→ Q.12 logits).
    #[serde(borrow)]
    pub head_turn: LinearRepr<'a>,
    /// Sigmoid table.
    pub sigmoid: &'a [u8],
    /// Tanh table.
    pub tanh: &'a [u8],
    /// Exp table.
    pub exp: &'a [u8],
}

/// A validated attention block.
#[derive(Clone, Copy, Debug)]
pub struct QAttn<'a> {
    /// Query projection.
    pub q: QLinear<'a>,
    /// Key projection.
    pub k: QLinear<'a>,
    /// Value projection.
    pub v: QLinear<'a>,
    /// Output projection.
    pub o: QLinear<'a>,
    /// Score requantisation.
    pub score: Requant,
}

/// A validated GRU.
#[derive(Clone, Copy, Debug)]
pub struct QGru<'a> {
    /// Input half.
    pub ih: QLinear<'a>,
    /// Hidden half.
    pub hh: QLinear<'a>,
}

/// Validated, zero-copy weights: every slice borrows the blob.
#[derive(Clone, Copy, Debug)]
pub struct Weights<'a> {
    /// Which human tokens the network reads.
    pub obs: Obs,
    /// Feature normalisation.
    pub norm: Norm,
    /// Diagnostic scales per [`Tensor`].
    pub scales: [f32; N_TENSORS],
    /// Ego MLP.
    pub ego: [QLinear<'a>; 2],
    /// Human MLP.
    pub human: [QLinear<'a>; 2],
    /// Dummy token (int16 LE bytes, length 2·D).
    pub dummy: &'a [u8],
    /// Cross-attention.
    pub cross: QAttn<'a>,
    /// Ego GRU.
    pub gru_ego: QGru<'a>,
    /// h_ego → GRU_int input scale.
    pub h_to_x2: Requant,
    /// Team attention.
    pub team: QAttn<'a>,
    /// Interaction GRU.
    pub gru_int: QGru<'a>,
    /// Speed head.
    pub head_speed: QLinear<'a>,
    /// Turn head.
    pub head_turn: QLinear<'a>,
    /// Sigmoid table.
    pub sigmoid: Table<'a>,
    /// Tanh table.
    pub tanh: Table<'a>,
    /// Exp table.
    pub exp: Table<'a>,
    /// Length of the whole blob.
    pub blob_len: usize,
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some([x, y]) => u16::from_le_bytes([*x, *y]),
        _ => 0,
    }
}

fn u32_at(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some([a, c, d, e]) => u32::from_le_bytes([*a, *c, *d, *e]),
        _ => 0,
    }
}

fn lin<'a>(
    r: &LinearRepr<'a>,
    rows: usize,
    cols: usize,
    name: &'static str,
) -> Result<QLinear<'a>, BlobError> {
    if usize::from(r.rows) != rows || usize::from(r.cols) != cols {
        return Err(BlobError::Tensor(name));
    }
    QLinear::checked(rows, cols, r.w, r.bias, r.mult, r.shift).ok_or(BlobError::Tensor(name))
}

fn attn<'a>(r: &AttnRepr<'a>, name: &'static str) -> Result<QAttn<'a>, BlobError> {
    if !r.score.is_valid() {
        return Err(BlobError::Tensor(name));
    }
    Ok(QAttn {
        q: lin(&r.q, D, D, name)?,
        k: lin(&r.k, D, D, name)?,
        v: lin(&r.v, D, D, name)?,
        o: lin(&r.o, D, D, name)?,
        score: r.score,
    })
}

fn gru<'a>(r: &GruRepr<'a>, name: &'static str) -> Result<QGru<'a>, BlobError> {
    Ok(QGru {
        ih: lin(&r.ih, GATES, GRU_IN, name)?,
        hh: lin(&r.hh, GATES, D, name)?,
    })
}

/// The header's architecture fields for this build, in header order.
pub const ARCH: [(usize, &str, u16); 4] = [
    (8, "ego_in", EGO_IN as u16),
    (10, "hum_in", HUM_IN as u16),
    (12, "hidden", D as u16),
    (14, "heads", HEADS as u16),
];

/// Writes the header for a payload (host tooling, and tests that forge blobs).
pub fn header(payload: &[u8]) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    let mut put = |at: usize, bytes: &[u8]| {
        if let Some(dst) = h.get_mut(at..at + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
    };
    put(0, &MAGIC);
    put(4, &VERSION.to_le_bytes());
    put(6, &SCHEME_QK12.to_le_bytes());
    for (at, _, v) in ARCH {
        put(at, &v.to_le_bytes());
    }
    put(16, &[N_SPEEDS as u8, N_TURNS as u8]);
    put(18, &(TABLE_LEN as u16).to_le_bytes());
    put(20, &(payload.len() as u32).to_le_bytes());
    let crc = checksum(h.get(..24).unwrap_or(&[]), payload);
    if let Some(dst) = h.get_mut(24..28) {
        dst.copy_from_slice(&crc.to_le_bytes());
    }
    h
}

/// CRC-32 over the first 24 header bytes followed by the payload.
pub fn checksum(head: &[u8], payload: &[u8]) -> u32 {
    let mut d = CRC.digest();
    d.update(head);
    d.update(payload);
    d.finalize()
}

impl<'a> Weights<'a> {
    /// The checked door: validates every byte of an untrusted blob (see the module docs).
    /// For a blob in flash pass a `&'static [u8]`; nothing is copied. Logs the outcome:
    /// `info` with the dimensions and CRC, or `warn` with the typed error.
    pub fn from_bytes(blob: &'a [u8]) -> Result<Self, BlobError> {
        match Self::parse(blob) {
            Ok((w, crc)) => {
                log::info!(
                    "weights loaded: {} bytes, crc {:#010x}, obs {}, hidden {}, heads {}, ego_in {}, hum_in {}, actions {}x{}",
                    blob.len(),
                    crc,
                    w.obs.name(),
                    D,
                    HEADS,
                    EGO_IN,
                    HUM_IN,
                    N_SPEEDS,
                    N_TURNS
                );
                Ok(w)
            }
            Err(e) => {
                log::warn!("weight blob rejected: {e:?}");
                Err(e)
            }
        }
    }

    /// [`Weights::from_bytes`]'s checks; `Ok` also carries the blob's CRC.
    fn parse(blob: &'a [u8]) -> Result<(Self, u32), BlobError> {
        let (head, payload) = match (blob.get(..HEADER_LEN), blob.get(HEADER_LEN..)) {
            (Some(h), Some(p)) => (h, p),
            _ => return Err(BlobError::TooShort),
        };
        if head.get(..4) != Some(&MAGIC[..]) {
            return Err(BlobError::Magic);
        }
        match u16_at(head, 4) {
            VERSION => {}
            v => return Err(BlobError::Version(v)),
        }
        match u16_at(head, 6) {
            SCHEME_QK12 => {}
            s => return Err(BlobError::Scheme(s)),
        }
        for (at, name, v) in ARCH {
            if u16_at(head, at) != v {
                return Err(BlobError::Arch(name));
            }
        }
        if head.get(16..18) != Some(&[N_SPEEDS as u8, N_TURNS as u8][..]) {
            return Err(BlobError::Arch("heads widths"));
        }
        if usize::from(u16_at(head, 18)) != TABLE_LEN {
            return Err(BlobError::Arch("table_len"));
        }
        if u32_at(head, 28) != 0 {
            return Err(BlobError::Reserved);
        }
        let plen = u32_at(head, 20);
        if plen as usize != payload.len() {
            return Err(BlobError::PayloadLength {
                header: plen,
                actual: payload.len(),
            });
        }
        let want = u32_at(head, 24);
        let got = checksum(head.get(..24).unwrap_or(&[]), payload);
        if want != got {
            return Err(BlobError::Checksum {
                header: want,
                computed: got,
            });
        }
        let (r, rest): (PayloadRepr<'a>, &[u8]) =
            postcard::take_from_bytes(payload).map_err(|_| BlobError::Decode)?;
        if !rest.is_empty() {
            return Err(BlobError::TrailingBytes);
        }
        Self::from_repr(&r, blob.len()).map(|w| (w, got))
    }

    /// Validates a decoded payload (shapes, requants, tables, constants).
    pub fn from_repr(r: &PayloadRepr<'a>, blob_len: usize) -> Result<Self, BlobError> {
        if !r.norm.is_valid() || !r.scales.iter().all(|s| s.is_finite() && *s > 0.0) {
            return Err(BlobError::Norm);
        }
        if r.dummy.len() != 2 * D {
            return Err(BlobError::Tensor("dummy"));
        }
        if !r.h_to_x2.is_valid() {
            return Err(BlobError::Tensor("h_to_x2"));
        }
        let table = |b: &'a [u8], n: &'static str| Table::checked(b).ok_or(BlobError::Table(n));
        Ok(Weights {
            obs: r.obs,
            norm: r.norm,
            scales: r.scales,
            ego: [
                lin(&r.ego[0], D, EGO_IN, "ego.0")?,
                lin(&r.ego[1], D, D, "ego.1")?,
            ],
            human: [
                lin(&r.human[0], D, HUM_IN, "human.0")?,
                lin(&r.human[1], D, D, "human.1")?,
            ],
            dummy: r.dummy,
            cross: attn(&r.cross, "cross")?,
            gru_ego: gru(&r.gru_ego, "gru_ego")?,
            h_to_x2: r.h_to_x2,
            team: attn(&r.team, "team")?,
            gru_int: gru(&r.gru_int, "gru_int")?,
            head_speed: lin(&r.head_speed, N_SPEEDS, D, "head_speed")?,
            head_turn: lin(&r.head_turn, N_TURNS, D, "head_turn")?,
            sigmoid: table(r.sigmoid, "sigmoid")?,
            tanh: table(r.tanh, "tanh")?,
            exp: table(r.exp, "exp")?,
            blob_len,
        })
    }

    /// The diagnostic real scale of a tensor (host tooling and tests).
    pub fn scale(&self, t: Tensor) -> f32 {
        self.scales.get(t.index()).copied().unwrap_or(1.0)
    }
}
