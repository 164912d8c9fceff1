//! NumPy `.npy` reading and writing of little-endian float32 arrays, through `npyz`.

use std::io::Cursor;
use std::path::Path;

use npyz::WriterBuilder;

use crate::error::{Error, Result};

/// The shape of a `.npy` file, from its header alone (`None` when it cannot be read; the
/// reader then reports why).
pub fn shape(path: &Path) -> Option<Vec<usize>> {
    let bytes = std::fs::read(path).ok()?;
    header_fits(&bytes, bytes.len() as u64).ok()?;
    let npy = npyz::NpyFile::new(&bytes[..]).ok()?;
    Some(npy.shape().iter().map(|&d| d as usize).collect())
}

/// Reads a C-order float32 or float64 array (float64 converted to f32, as the fast-depth
/// authors' own inputs are float64), returning its shape and values.
pub fn read_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bytes =
        std::fs::read(path).map_err(|e| Error::input(path, format!("cannot be read: {e}")))?;
    parse_f32(&bytes, path)
}

/// [`read_f32`] of a file's bytes already in memory; `path` names it in errors.
pub fn parse_f32(bytes: &[u8], path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bad = |why: String| Error::input(path, format!("is not a valid .npy file: {why}"));
    header_fits(bytes, bytes.len() as u64).map_err(bad)?;
    let mut cursor = Cursor::new(bytes);
    let header = npyz::NpyFile::new(&mut cursor)
        .map_err(|e| bad(e.to_string()))?
        .header()
        .clone();
    let data = &bytes[cursor.position() as usize..];
    let width = match header.dtype() {
        npyz::DType::Plain(t) if t.to_string() == "<f4" => 4,
        npyz::DType::Plain(t) if t.to_string() == "<f8" => 8,
        npyz::DType::Plain(t) => {
            return Err(Error::input(
                path,
                format!("has dtype '{t}'; expected float32 ('<f4') or float64 ('<f8')"),
            ));
        }
        other => {
            return Err(Error::input(
                path,
                format!(
                    "has dtype {}; expected float32 ('<f4') or float64 ('<f8')",
                    other.descr()
                ),
            ));
        }
    };
    if header.order() == npyz::Order::Fortran {
        return Err(Error::input(path, "is Fortran-ordered; expected C order"));
    }
    let shape: Vec<usize> = header.shape().iter().map(|&d| d as usize).collect();
    // Checked before reading, so a header that claims more than the file holds allocates
    // nothing.
    let needed = header.len().checked_mul(width);
    if needed != Some(data.len() as u64) {
        return Err(bad(format!(
            "shape {shape:?} needs {} data bytes, file has {}",
            needed.map_or("too many".to_string(), |n| n.to_string()),
            data.len()
        )));
    }
    let npy = npyz::NpyFile::with_header(header, data);
    let values = if width == 4 {
        npy.into_vec::<f32>()
    } else {
        npy.into_vec::<f64>()
            .map(|v| v.into_iter().map(|x| x as f32).collect())
    }
    .map_err(|e| bad(e.to_string()))?;
    Ok((shape, values))
}

/// Checks that the header length a file's first bytes claim fits in its `file_len` bytes.
/// `npyz` allocates the claimed length before reading it (up to 4 GiB in format 2 and 3),
/// so a 200-byte file could otherwise make it allocate gigabytes.
fn header_fits(prefix: &[u8], file_len: u64) -> std::result::Result<(), String> {
    if prefix.len() < 10 || &prefix[..6] != b"\x93NUMPY" {
        return Err("it does not start with the .npy magic bytes".into());
    }
    let (start, claimed) = match prefix[6] {
        1 => (10, u64::from(u16::from_le_bytes([prefix[8], prefix[9]]))),
        2 | 3 if prefix.len() >= 12 => (
            12,
            u64::from(u32::from_le_bytes([
                prefix[8], prefix[9], prefix[10], prefix[11],
            ])),
        ),
        2 | 3 => return Err("the header is truncated".into()),
        v => {
            return Err(format!(
                "format version {v} is unknown (1, 2 or 3 expected)"
            ));
        }
    };
    if start + claimed > file_len {
        return Err(format!(
            "the header claims {claimed} bytes but the file holds {file_len} in all"
        ));
    }
    if claimed > MAX_HEADER {
        return Err(format!(
            "the header is {claimed} bytes; at most {MAX_HEADER} are read (as numpy does)"
        ));
    }
    // The header is a Python literal. npyz's parser backtracks exponentially on deep
    // nesting (40 brackets took over 20 s when fuzzed); a float array's header nests two
    // deep (a dict holding the shape tuple), structured dtypes a few more.
    if let Some(header) = prefix.get(start as usize..(start + claimed) as usize) {
        let mut depth = 0usize;
        for &b in header {
            match b {
                b'[' | b'(' | b'{' => depth += 1,
                b']' | b')' | b'}' => depth = depth.saturating_sub(1),
                _ => {}
            }
            if depth > MAX_NESTING {
                return Err(format!(
                    "the header nests more than {MAX_NESTING} brackets deep"
                ));
            }
        }
    }
    Ok(())
}

/// numpy's own default limit on the header of a file it loads (`max_header_size`).
const MAX_HEADER: u64 = 10_000;

/// Brackets a header may nest (a float array's nests 2).
const MAX_NESTING: usize = 4;

/// The bytes of a float32 `.npy` of `shape` holding `values`.
pub fn to_bytes(shape: &[usize], values: &[f32]) -> Vec<u8> {
    let mut out = Vec::new();
    let dims: Vec<u64> = shape.iter().map(|&d| d as u64).collect();
    let mut w = npyz::WriteOptions::new()
        .default_dtype()
        .shape(&dims)
        .writer(&mut out)
        .begin_nd()
        .expect("writing to memory");
    w.extend(values.iter().copied()).expect("writing to memory");
    w.finish().expect("writing to memory");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.npy");
        std::fs::write(&p, to_bytes(&[2, 3], &[1.0, 2.0, 3.0, 4.0, 5.0, -6.5])).unwrap();
        let (shape, v) = read_f32(&p).unwrap();
        assert_eq!(shape, vec![2, 3]);
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0, 5.0, -6.5]);
        // 6 values of data after a header padded to a 64-byte boundary.
        assert_eq!((to_bytes(&[2, 3], &[0.0; 6]).len() - 24) % 64, 0);
    }

    #[test]
    fn float64_arrays_are_read_as_f32() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f64.npy");
        let mut out = Vec::new();
        let mut w = npyz::WriteOptions::new()
            .default_dtype()
            .shape(&[3])
            .writer(&mut out)
            .begin_nd()
            .unwrap();
        w.extend([0.1f64, -2.5, 1e-3]).unwrap();
        w.finish().unwrap();
        std::fs::write(&p, out).unwrap();
        let (shape, v) = read_f32(&p).unwrap();
        assert_eq!(shape, vec![3]);
        assert_eq!(v, vec![0.1f64 as f32, -2.5, 1e-3f64 as f32]);
        assert_eq!(super::shape(&p), Some(vec![3]));
    }

    #[test]
    fn a_header_length_past_the_end_of_the_file_is_an_error_without_allocating_it() {
        // Format 3 stores a 4-byte header length: here 3.4 GB, in a 20-byte file.
        let mut bytes = b"\x93NUMPY\x03\x00".to_vec();
        bytes.extend_from_slice(&0xce84_ff8au32.to_le_bytes());
        bytes.extend_from_slice(b"{'descr': '<f4'");
        let e = parse_f32(&bytes, Path::new("big.npy"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the header claims 3464822666 bytes but the file holds 27"),
            "{e}"
        );
        let e = parse_f32(b"\x93NUMPY\x09\x00\x10\x00", Path::new("v9.npy")).unwrap_err();
        assert!(e.to_string().contains("format version 9 is unknown"), "{e}");
    }

    #[test]
    fn a_deeply_nested_header_is_refused_before_it_is_parsed() {
        // The fuzzer's hang: a header with 40 nested brackets kept npyz's parser busy for
        // more than 20 s.
        let mut header = format!("{{'descr': '<f4', {}'shape': (3,), }}", "[".repeat(40));
        header.push_str(&" ".repeat(63 - (header.len() + 10) % 64));
        header.push('\n');
        let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
        bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
        bytes.extend_from_slice(header.as_bytes());
        bytes.extend_from_slice(&[0; 12]);
        let t = std::time::Instant::now();
        let e = parse_f32(&bytes, Path::new("deep.npy"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nests more than 4 brackets deep"), "{e}");
        assert!(t.elapsed() < std::time::Duration::from_secs(1));
    }

    #[test]
    fn a_header_claiming_more_data_than_the_file_holds_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("short.npy");
        let mut bytes = to_bytes(&[1000, 1000], &vec![0.0; 1_000_000]);
        bytes.truncate(1000);
        std::fs::write(&p, bytes).unwrap();
        let e = read_f32(&p).unwrap_err().to_string();
        assert!(e.contains("needs 4000000 data bytes"), "{e}");
    }
}
