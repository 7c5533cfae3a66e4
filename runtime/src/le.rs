//! Little-endian reads from byte tables (the blob's tables are byte slices
//! of any alignment), bounds-checked: `None` past the end.

fn bytes<const N: usize>(b: &[u8], offset: usize) -> Option<[u8; N]> {
    b.get(offset..offset.checked_add(N)?)?.try_into().ok()
}

/// The `u16` at byte `offset`.
pub(crate) fn u16_le(b: &[u8], offset: usize) -> Option<u16> {
    bytes(b, offset).map(u16::from_le_bytes)
}

/// The `u32` at byte `offset`.
pub(crate) fn u32_le(b: &[u8], offset: usize) -> Option<u32> {
    bytes(b, offset).map(u32::from_le_bytes)
}

/// Element `index` of a table of `u16`.
pub(crate) fn u16_item(b: &[u8], index: usize) -> Option<u16> {
    u16_le(b, index.checked_mul(2)?)
}

/// Element `index` of a table of `i32`.
pub(crate) fn i32_item(b: &[u8], index: usize) -> Option<i32> {
    bytes(b, index.checked_mul(4)?).map(i32::from_le_bytes)
}

/// Element `index` of a table of `f32`.
pub(crate) fn f32_item(b: &[u8], index: usize) -> Option<f32> {
    bytes(b, index.checked_mul(4)?).map(f32::from_le_bytes)
}
