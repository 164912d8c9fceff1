//! The raw frame codec of `wgdepth stream` (for ffmpeg pipes): rgb24 frames in, depth frames
//! out, each a fixed number of bytes with no header, so a frame is known only by its size.

use std::io::{ErrorKind, Read};

use crate::colormap;
use crate::error::{Error, Result};
use crate::ops::near_high;
use crate::sense::Larger;
use crate::tensor::{Size, Tensor};

crate::named_enum! {
    /// What each depth frame holds.
    pub enum FrameEncoding {
        /// f32 per pixel, little-endian, the network's own values.
        RawF32 = "raw-f32",
        /// 1 byte per pixel, near = bright, normalised per frame (1st-99th percentile).
        Gray8 = "gray8",
        /// 2 bytes per pixel, little-endian, as `Gray8` otherwise.
        Gray16 = "gray16",
    }
}

/// The bytes of one rgb24 frame of `size`.
pub fn rgb24_len(size: Size) -> usize {
    size.w * size.h * 3
}

/// Fills `buf` with the next frame: `false` at a clean end of the stream (no byte of a new
/// frame), an error when the stream ends inside one. `frame` (counted from 1) names the frame
/// in that error.
pub fn read_frame(input: &mut impl Read, buf: &mut [u8], frame: usize) -> Result<bool> {
    let mut got = 0;
    while got < buf.len() {
        match input.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            // A signal arrived mid-read; nothing was lost.
            Err(e) if e.kind() == ErrorKind::Interrupted => {}
            Err(e) => return Err(Error::input("stdin", format!("cannot be read: {e}"))),
        }
    }
    match got {
        0 => Ok(false),
        n if n == buf.len() => Ok(true),
        n => Err(Error::input(
            "stdin",
            format!("ends inside frame {frame}: {n} of its {} bytes", buf.len()),
        )),
    }
}

/// An rgb24 frame of `size` as the network's input: `size.h x size.w x 3`, bytes / 255.
pub fn decode_rgb24(bytes: &[u8], size: Size) -> Tensor {
    let data = bytes.iter().map(|&b| b as f32 / 255.0).collect();
    Tensor::new(size.h, size.w, 3, data)
}

/// One depth frame (`h x w x 1`) as bytes; `larger` says which way is near for the grey
/// encodings.
pub fn encode_frame(depth: &Tensor, encoding: FrameEncoding, larger: Larger) -> Vec<u8> {
    match encoding {
        FrameEncoding::RawF32 => depth.data.iter().flat_map(|v| v.to_le_bytes()).collect(),
        FrameEncoding::Gray8 => grey(depth, larger)
            .iter()
            .map(|v| (v * 255.0).round() as u8)
            .collect(),
        FrameEncoding::Gray16 => grey(depth, larger)
            .iter()
            .flat_map(|v| ((v * 65535.0).round() as u16).to_le_bytes())
            .collect(),
    }
}

/// The frame's values in `[0, 1]`, near = 1.
fn grey(depth: &Tensor, larger: Larger) -> Vec<f32> {
    let near: Vec<f32> = depth.data.iter().map(|&v| near_high(v, larger)).collect();
    colormap::normalize(&near)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A reader that hands out at most `chunk` bytes a call, after one interruption, as a
    /// pipe may.
    struct Trickle {
        data: Vec<u8>,
        at: usize,
        chunk: usize,
        interrupted: bool,
    }

    impl Read for Trickle {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if !self.interrupted {
                self.interrupted = true;
                return Err(ErrorKind::Interrupted.into());
            }
            let n = self.chunk.min(buf.len()).min(self.data.len() - self.at);
            buf[..n].copy_from_slice(&self.data[self.at..self.at + n]);
            self.at += n;
            Ok(n)
        }
    }

    fn trickle(data: &[u8], chunk: usize) -> Trickle {
        Trickle {
            data: data.to_vec(),
            at: 0,
            chunk,
            interrupted: false,
        }
    }

    #[test]
    fn frames_are_read_whole_across_short_reads_and_end_cleanly() {
        let mut input = trickle(&[1, 2, 3, 4, 5, 6], 4);
        let mut buf = [0u8; 3];
        assert!(read_frame(&mut input, &mut buf, 1).unwrap());
        assert_eq!(buf, [1, 2, 3]);
        assert!(read_frame(&mut input, &mut buf, 2).unwrap());
        assert_eq!(buf, [4, 5, 6]);
        assert!(!read_frame(&mut input, &mut buf, 3).unwrap());
    }

    #[test]
    fn a_stream_ending_inside_a_frame_names_it_and_its_bytes() {
        let mut input = trickle(&[1, 2, 3, 4, 5], 2);
        let mut buf = [0u8; 3];
        assert!(read_frame(&mut input, &mut buf, 1).unwrap());
        let e = read_frame(&mut input, &mut buf, 2).unwrap_err();
        assert_eq!(
            e.to_string(),
            "input 'stdin' ends inside frame 2: 2 of its 3 bytes"
        );
    }

    #[test]
    fn rgb24_bytes_become_unit_floats_in_row_order() {
        let size = Size { w: 2, h: 1 };
        assert_eq!(rgb24_len(size), 6);
        let t = decode_rgb24(&[0, 51, 255, 102, 0, 0], size);
        assert_eq!((t.h, t.w, t.c), (1, 2, 3));
        assert_eq!(t.data, vec![0.0, 0.2, 1.0, 0.4, 0.0, 0.0]);
    }

    #[test]
    fn raw_frames_are_the_values_little_endian() {
        let depth = Tensor::new(1, 2, 1, vec![1.0, -2.5]);
        assert_eq!(
            encode_frame(&depth, FrameEncoding::RawF32, Larger::Nearer),
            vec![0x00, 0x00, 0x80, 0x3f, 0x00, 0x00, 0x20, 0xc0]
        );
    }

    #[test]
    fn grey_frames_put_near_bright_for_either_sense() {
        // Nearer: 0, 1, 2 span the range, the middle rounding up (127.5, 32767.5).
        let disparity = Tensor::new(1, 3, 1, vec![0.0, 1.0, 2.0]);
        assert_eq!(
            encode_frame(&disparity, FrameEncoding::Gray8, Larger::Nearer),
            vec![0, 128, 255]
        );
        assert_eq!(
            encode_frame(&disparity, FrameEncoding::Gray16, Larger::Nearer),
            vec![0x00, 0x00, 0x00, 0x80, 0xff, 0xff]
        );
        // Farther: 1 m is nearest; 1/2 = 0.5 sits a third of the way from 1/4 to 1.
        let depth = Tensor::new(1, 3, 1, vec![1.0, 2.0, 4.0]);
        assert_eq!(
            encode_frame(&depth, FrameEncoding::Gray8, Larger::Farther),
            vec![255, 85, 0]
        );
    }

    #[test]
    fn encodings_are_named_as_the_command_line_spells_them() {
        assert_eq!(FrameEncoding::names(), "raw-f32, gray8 or gray16");
        assert_eq!("gray16".parse(), Ok(FrameEncoding::Gray16));
    }
}
