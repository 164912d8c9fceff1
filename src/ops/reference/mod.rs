//! Plain, single-threaded CPU implementations of every op: the yardstick each GPU kernel is
//! tested against. They favour obviousness over speed, but loop in an order (output channel
//! innermost over contiguous weights) that lets the compiler vectorise, so whole networks
//! still run in seconds.

mod binary;
mod conv2d;
mod depth_to_space;
mod depthwise;
mod image;
mod pad;
mod pointwise;
mod pool;
mod resize;
mod transposed_conv;

pub use binary::binary;
pub use conv2d::conv2d;
pub use depth_to_space::depth_to_space;
pub use depthwise::depthwise;
pub use image::{blend, blur1d, focus_mask, occlude, range};
pub use pad::pad;
pub use pointwise::pointwise;
pub use pool::pool;
pub use resize::{resample, resize};
pub use transposed_conv::transposed_conv;
