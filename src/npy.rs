//! NumPy `.npy` reading and writing of little-endian float32 arrays, through `npyz`.

use std::io::Cursor;
use std::path::Path;

use npyz::WriterBuilder;

use crate::error::{Error, Result};

/// The shape of a `.npy` file, from its header alone (`None` when it cannot be read; the
/// reader then reports why).
pub fn shape(path: &Path) -> Option<Vec<usize>> {
    let file = std::fs::File::open(path).ok()?;
    let npy = npyz::NpyFile::new(std::io::BufReader::new(file)).ok()?;
    Some(npy.shape().iter().map(|&d| d as usize).collect())
}

/// Reads a C-order float32 or float64 array (float64 converted to f32, as the fast-depth
/// authors' own inputs are float64), returning its shape and values.
pub fn read_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>)> {
    let bytes =
        std::fs::read(path).map_err(|e| Error::input(path, format!("cannot be read: {e}")))?;
    let bad = |why: String| Error::input(path, format!("is not a valid .npy file: {why}"));
    let mut cursor = Cursor::new(&bytes[..]);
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
