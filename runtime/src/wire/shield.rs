//! The wall shield over the wire: the map travels in [`ShieldChunk`]s, once per building (it
//! survives [`super::Reset`]s), and [`ShieldAssembly`] puts it together on the robot.
//!
//! A 320 × 160-cell map is 6 400 bytes of bitmap, more than one frame's body, so the host
//! sends it in chunks of at most [`SHIELD_CHUNK`] bytes, in order. Every chunk repeats the
//! map's geometry and the kinematics (≈ 50 bytes), so each one is checked on its own: a chunk
//! at offset 0 starts a new map; any other must continue the one being assembled (same header,
//! next offset). The shield is active once the last byte has arrived; until then, and if no
//! map is ever sent, the robot acts on its policy's greedy action alone.
use crate::shield::{Kinematics, Shield, ShieldError, WallMap};
use heapless::Vec;
use serde::{Deserialize, Serialize};

/// Bitmap bytes one chunk carries at most.
pub const SHIELD_CHUNK: usize = 2048;

/// Part of the wall map, with the header that makes it self-describing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShieldChunk {
    /// Cells along x.
    pub nx: u16,
    /// Cells along y.
    pub ny: u16,
    /// Cell size, metres.
    pub cell: f32,
    /// The robot's kinematics.
    pub kin: Kinematics,
    /// Byte offset of `bits` in the bitmap.
    pub offset: u32,
    /// Bitmap bytes (bit `iy · nx + ix`, LSB first, 1 = wall).
    pub bits: Vec<u8, SHIELD_CHUNK>,
}

impl ShieldChunk {
    /// The chunks that carry `shield`, in order.
    pub fn split<const B: usize>(shield: &Shield<B>) -> impl Iterator<Item = ShieldChunk> + '_ {
        let (nx, ny, cell) = shield.map.size();
        shield
            .map
            .bits()
            .chunks(SHIELD_CHUNK)
            .enumerate()
            .map(move |(i, c)| ShieldChunk {
                nx,
                ny,
                cell,
                kin: shield.kin,
                offset: (i * SHIELD_CHUNK) as u32,
                bits: Vec::from_slice(c).unwrap_or_default(),
            })
    }
}

/// Reply to a [`ShieldChunk`]: bitmap bytes received so far of `total`; the shield is active
/// when they are equal.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShieldAck {
    /// Bytes received, in order, of the map being assembled.
    pub received: u32,
    /// Bytes of the whole bitmap.
    pub total: u32,
}

/// Why a chunk was rejected (the assembly is then unchanged).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ChunkError {
    /// The header's map or kinematics are invalid.
    Shield(ShieldError),
    /// The chunk does not continue the map being assembled (its offset; also when no map is
    /// being assembled and the offset is not 0).
    OutOfOrder(u32),
    /// The chunk's header differs from the map being assembled.
    HeaderChanged,
}

/// The map being received, and the shield once it is whole.
#[derive(Clone, Debug, Default)]
pub struct ShieldAssembly<const B: usize = { crate::config::MAX_MAP_BYTES }> {
    shield: Option<Shield<B>>,
    received: u32,
}

impl<const B: usize> ShieldAssembly<B> {
    /// Nothing received.
    pub const fn new() -> Self {
        ShieldAssembly {
            shield: None,
            received: 0,
        }
    }

    /// The shield, once every byte of its map has arrived.
    pub fn active(&self) -> Option<&Shield<B>> {
        self.shield
            .as_ref()
            .filter(|s| self.received as usize == s.map.bits().len())
    }

    /// Takes one chunk.
    pub fn push(&mut self, c: &ShieldChunk) -> Result<ShieldAck, ChunkError> {
        let kin = Kinematics::new(
            c.kin.dt,
            c.kin.speeds,
            c.kin.turns,
            c.kin.max_speed,
            c.kin.max_accel,
            c.kin.radius,
        )
        .map_err(ChunkError::Shield)?;
        if c.offset == 0 {
            let mut map = WallMap::new(c.nx, c.ny, c.cell).map_err(ChunkError::Shield)?;
            map.write_bits(0, &c.bits).map_err(ChunkError::Shield)?;
            self.shield = Some(Shield { map, kin });
            self.received = c.bits.len() as u32;
        } else {
            let received = self.received;
            let s = self
                .shield
                .as_mut()
                .filter(|_| c.offset == received)
                .ok_or(ChunkError::OutOfOrder(c.offset))?;
            if s.map.size() != (c.nx, c.ny, c.cell) || s.kin != kin {
                return Err(ChunkError::HeaderChanged);
            }
            s.map
                .write_bits(c.offset as usize, &c.bits)
                .map_err(ChunkError::Shield)?;
            self.received = received.saturating_add(c.bits.len() as u32);
        }
        let total = self
            .shield
            .as_ref()
            .map_or(0, |s| s.map.bits().len() as u32);
        Ok(ShieldAck {
            received: self.received,
            total,
        })
    }
}
