//! The sorted-table file a TensorFlow checkpoint's `.index` is (TensorFlow's `lib/io/table`,
//! LevelDB's format): data blocks of prefix-compressed key/value entries with restart points,
//! an index block whose values are the data blocks' handles, and a 48-byte footer holding the
//! index block's handle and the magic number. Every block's CRC-32C is checked and every
//! offset bounded before it is followed.

/// The footer's magic number (`kTableMagicNumber`).
const MAGIC: u64 = 0xdb47_7524_8b80_fb57;
/// Two block handles of at most 20 bytes each, padded, and the magic.
const FOOTER: usize = 48;
/// A block's trailer: its compression type and masked CRC-32C.
const TRAILER: usize = 5;

/// A table's entries: each key (restored from its shared prefix) and its value's bytes.
pub type Entries<'a> = Vec<(Vec<u8>, &'a [u8])>;

/// CRC-32C (Castagnoli) of `bytes`, as TensorFlow's `crc32c::Value` computes it.
pub fn crc32c(bytes: &[u8]) -> u32 {
    const TABLE: [u32; 256] = {
        let mut t = [0u32; 256];
        let mut i = 0;
        while i < 256 {
            let mut c = i as u32;
            let mut k = 0;
            while k < 8 {
                c = if c & 1 != 0 {
                    0x82f6_3b78 ^ (c >> 1)
                } else {
                    c >> 1
                };
                k += 1;
            }
            t[i] = c;
            i += 1;
        }
        t
    };
    !bytes.iter().fold(!0u32, |c, &b| {
        TABLE[((c ^ b as u32) & 0xff) as usize] ^ (c >> 8)
    })
}

/// `crc32c::Mask`: what TensorFlow stores, so that a CRC of data holding CRCs stays strong.
pub fn masked(crc: u32) -> u32 {
    crc.rotate_right(15).wrapping_add(0xa282_ead8)
}

/// A varint64 at `bytes[*at..]`, advancing `at`.
pub fn varint(bytes: &[u8], at: &mut usize) -> Result<u64, String> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let b = *bytes
            .get(*at)
            .ok_or_else(|| format!("a varint runs past the end at byte {at}"))?;
        *at += 1;
        v |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err(format!("a varint longer than 10 bytes ends at byte {at}"))
}

/// The bytes of the block at the handle read from `handle` (offset, size), its CRC checked.
fn block<'a>(file: &'a [u8], handle: &[u8], what: &str) -> Result<&'a [u8], String> {
    let mut at = 0;
    let offset = varint(handle, &mut at)?;
    let size = varint(handle, &mut at)?;
    let end = offset
        .checked_add(size)
        .and_then(|e| e.checked_add(TRAILER as u64))
        .filter(|&e| e <= file.len() as u64)
        .ok_or_else(|| {
            format!(
                "{what} block at {offset} of {size} bytes lies past the end ({} bytes)",
                file.len()
            )
        })?;
    let (offset, end) = (offset as usize, end as usize);
    let body = &file[offset..end - TRAILER + 1];
    let stored = u32::from_le_bytes(file[end - 4..end].try_into().unwrap());
    if masked(crc32c(body)) != stored {
        return Err(format!("{what} block at {offset}: CRC-32C mismatch"));
    }
    match body[body.len() - 1] {
        0 => Ok(&body[..body.len() - 1]),
        1 => Err(format!(
            "{what} block at {offset} is Snappy-compressed; TensorFlow writes checkpoints \
             uncompressed, and wgdepth reads those"
        )),
        t => Err(format!(
            "{what} block at {offset}: unknown compression type {t}"
        )),
    }
}

/// The entries of one block, keys restored from their shared prefixes.
fn entries<'a>(block: &'a [u8], what: &str) -> Result<Entries<'a>, String> {
    let n = block
        .len()
        .checked_sub(4)
        .map(|at| u32::from_le_bytes(block[at..].try_into().unwrap()) as usize)
        .ok_or_else(|| format!("{what} block of {} bytes has no restart count", block.len()))?;
    let end = n
        .checked_add(1)
        .and_then(|k| k.checked_mul(4))
        .and_then(|r| block.len().checked_sub(r))
        .ok_or_else(|| format!("{what} block claims {n} restart points, more than it holds"))?;
    let (mut at, mut key, mut out) = (0usize, Vec::<u8>::new(), Vec::new());
    while at < end {
        let shared = varint(block, &mut at)? as usize;
        let fresh = varint(block, &mut at)? as usize;
        let len = varint(block, &mut at)? as usize;
        if shared > key.len() {
            return Err(format!(
                "{what} block entry at {at} shares {shared} bytes of a {}-byte key",
                key.len()
            ));
        }
        let value_at = at
            .checked_add(fresh)
            .filter(|&v| v.checked_add(len).is_some_and(|e| e <= end))
            .ok_or_else(|| format!("{what} block entry at {at} runs past its block"))?;
        key.truncate(shared);
        key.extend_from_slice(&block[at..value_at]);
        out.push((key.clone(), &block[value_at..value_at + len]));
        at = value_at + len;
    }
    Ok(out)
}

/// Every key and value of the table `file`, in key order.
pub fn read(file: &[u8]) -> Result<Entries<'_>, String> {
    if file.len() < FOOTER {
        return Err(format!(
            "{} bytes, shorter than a table's {FOOTER}-byte footer",
            file.len()
        ));
    }
    let footer = &file[file.len() - FOOTER..];
    if u64::from_le_bytes(footer[40..].try_into().unwrap()) != MAGIC {
        return Err("no table magic number at its end: not a TensorFlow checkpoint index".into());
    }
    let mut at = 0;
    // The metaindex handle comes first; TensorFlow's checkpoints keep nothing in it.
    varint(footer, &mut at)?;
    varint(footer, &mut at)?;
    let index = block(file, &footer[at..], "index")?;
    let mut out: Entries = Vec::new();
    for (_, handle) in entries(index, "index")? {
        for (key, value) in entries(block(file, handle, "data")?, "data")? {
            if out.last().is_some_and(|(last, _)| *last >= key) {
                return Err(format!(
                    "key '{}' is out of order (a table is sorted)",
                    String::from_utf8_lossy(&key)
                ));
            }
            out.push((key, value));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        // RFC 3720's check value for "123456789", and TensorFlow's crc32c_test masks.
        assert_eq!(crc32c(b"123456789"), 0xe306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8a91_36aa);
        assert_eq!(masked(0), 0xa282_ead8);
    }

    #[test]
    fn varints_and_their_ends() {
        let mut at = 0;
        assert_eq!(varint(&[0xac, 0x02, 0x01], &mut at), Ok(300));
        assert_eq!(at, 2);
        assert!(varint(&[0x80], &mut 0).is_err());
        assert!(varint(&[0xff; 11], &mut 0).is_err());
    }
}
