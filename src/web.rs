//! The browser build's JavaScript API (wasm32 only, through wasm-bindgen): the same graphs and
//! WGSL kernels as native, on the page's WebGPU device. Everything is asynchronous, since a
//! browser answers the GPU only from its event loop; weights come as bytes the page fetched,
//! images as the RGBA pixels of a canvas. `web/` holds the demo page that uses it.
//!
//! ```js
//! import init, { Depth } from "./pkg/wgdepth.js";
//! await init();
//! const depth = await Depth.create("pydnet-v1", weightBytes, "optimized_pydnet++.tflite", 0, 0);
//! const frame = await depth.frame(imageData.data, width, height, false); // RGBA, photo size
//! ```

use std::cell::RefCell;
use std::rc::Rc;

use wasm_bindgen::prelude::*;

use crate::bokeh::{self, BokehOptions};
use crate::gpu::{GpuContext, GpuGraph, GpuOptions};
use crate::graph::Graph;
use crate::image_io;
use crate::models::{self, Arch, LoadRequest, LoadedModel};
use crate::tensor::{Size, Tensor};

fn js(e: crate::Error) -> JsError {
    JsError::new(&e.to_string())
}

/// A network on the page's GPU, with the bokeh graph for the last photo size asked for.
struct State {
    ctx: GpuContext,
    model: LoadedModel,
    gpu: GpuGraph,
    /// (photo size, the network followed by the bokeh effect at that size).
    bokeh: Option<(Size, GpuGraph)>,
}

/// A depth network loaded in the browser.
#[wasm_bindgen]
pub struct Depth {
    state: Rc<RefCell<Option<State>>>,
    arch: Arch,
    size: Size,
    adapter: String,
}

#[wasm_bindgen]
impl Depth {
    /// Opens the page's WebGPU device and loads `model` (`pydnet-v1`, `pydnet`, `fastdepth`,
    /// `pydnet-kitti`) from `weights`, the bytes of a `.tflite` or `.safetensors` file named
    /// `file_name`, at `width` x `height` (0 x 0: the network's default size). The networks
    /// that are not bundled take their authors' file the same way: `midas-small` its `.onnx`
    /// or `.tflite`, `monodepth2` a release `.zip`, `dsnet` a `.zip` of its checkpoint.
    pub async fn create(
        model: String,
        weights: Vec<u8>,
        file_name: String,
        width: u32,
        height: u32,
    ) -> Result<Depth, JsError> {
        let arch: Arch = model.parse().map_err(js)?;
        let size = (width > 0 && height > 0).then(|| Size::new(width as usize, height as usize));
        let req = LoadRequest {
            arch: Some(arch),
            size,
            ..Default::default()
        };
        let model = models::load_bytes(&weights, &file_name, &req).map_err(js)?;
        let ctx = GpuContext::request(None).await.map_err(js)?;
        let gpu = GpuGraph::create_async(&ctx, &model.graph, GpuOptions::default())
            .await
            .map_err(js)?;
        let size = model.config.size;
        let adapter = ctx.describe();
        Ok(Depth {
            state: Rc::new(RefCell::new(Some(State {
                ctx,
                model,
                gpu,
                bokeh: None,
            }))),
            arch,
            size,
            adapter,
        })
    }

    /// The network's name.
    #[wasm_bindgen(getter)]
    pub fn model(&self) -> String {
        self.arch.name().to_string()
    }

    /// The network's input width.
    #[wasm_bindgen(getter)]
    pub fn width(&self) -> u32 {
        self.size.w as u32
    }

    /// The network's input height.
    #[wasm_bindgen(getter)]
    pub fn height(&self) -> u32 {
        self.size.h as u32
    }

    /// The adapter, as `wgdepth info` names it.
    #[wasm_bindgen(getter)]
    pub fn adapter(&self) -> String {
        self.adapter.clone()
    }

    /// The network's raw output on the RGBA photo `rgba` (`width` x `height`, resized to the
    /// network's size as `wgdepth run` does): `[h * w]` values at network (or, for
    /// pydnet-kitti, half) resolution; see [`Depth::raw_width`].
    pub async fn raw(&self, rgba: Vec<u8>, width: u32, height: u32) -> Result<Vec<f32>, JsError> {
        let photo = photo(&rgba, width, height)?;
        let input = image_io::resized(&photo, self.size);
        let out = self.with_gpu(|s| &s.gpu, &[&input]).await?;
        Ok(out.data)
    }

    /// The width of [`Depth::raw`]'s map.
    #[wasm_bindgen(getter)]
    pub fn raw_width(&self) -> u32 {
        self.output_size().w as u32
    }

    /// The height of [`Depth::raw`]'s map.
    #[wasm_bindgen(getter)]
    pub fn raw_height(&self) -> u32 {
        self.output_size().h as u32
    }

    /// One frame for the page, RGBA at the photo's size: the colour depth map (magma, near
    /// bright, as `wgdepth run --output` writes it), or with `bokeh` the photo with its far
    /// side blurred (as `wgdepth bokeh --feather 0.1`, its other options the defaults).
    pub async fn frame(
        &self,
        rgba: Vec<u8>,
        width: u32,
        height: u32,
        bokeh: bool,
    ) -> Result<Vec<u8>, JsError> {
        let photo = photo(&rgba, width, height)?;
        let input = image_io::resized(&photo, self.size);
        let rgb = if bokeh {
            self.ensure_bokeh(photo.size()).await?;
            let out = self
                .with_gpu(
                    |s| s.bokeh.as_ref().map_or(&s.gpu, |(_, g)| g),
                    &[&input, &photo],
                )
                .await?;
            out.data
                .iter()
                .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
                .collect()
        } else {
            let depth = self.with_gpu(|s| &s.gpu, &[&input]).await?;
            image_io::color_map(&depth, photo.size(), self.arch.larger())
        };
        Ok(rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect())
    }
}

impl Depth {
    fn output_size(&self) -> Size {
        self.state.borrow().as_ref().map_or(self.size, |s| {
            s.model.graph.shape(s.model.graph.output).size()
        })
    }

    /// Builds (once per photo size) the network followed by the bokeh effect.
    async fn ensure_bokeh(&self, photo: Size) -> Result<(), JsError> {
        let graph = {
            let state = self.state.borrow();
            let s = state.as_ref().ok_or_else(busy)?;
            if s.bokeh.as_ref().is_some_and(|(size, _)| *size == photo) {
                return Ok(());
            }
            let mut g: Graph = s.model.graph.clone();
            let nodes = bokeh::append(&mut g, photo, self.arch.larger(), &BOKEH).map_err(js)?;
            g.output = nodes.output;
            g
        };
        let mut s = self.take()?;
        let made = GpuGraph::create_async(&s.ctx, &graph, GpuOptions::default()).await;
        let result = made.map(|g| s.bokeh = Some((photo, g))).map_err(js);
        *self.state.borrow_mut() = Some(s);
        result
    }

    /// The state, out of its cell while a frame runs, so that no borrow lives across an
    /// await and a second frame started meanwhile is refused.
    fn take(&self) -> Result<State, JsError> {
        self.state.borrow_mut().take().ok_or_else(busy)
    }

    /// Runs the graph `which` picks on `inputs`, one frame at a time.
    async fn with_gpu(
        &self,
        which: impl Fn(&State) -> &GpuGraph,
        inputs: &[&Tensor],
    ) -> Result<Tensor, JsError> {
        let s = self.take()?;
        let out = which(&s).run_inputs_async(inputs).await;
        *self.state.borrow_mut() = Some(s);
        out.map_err(js)
    }
}

/// The page's bokeh: the defaults with a soft band, so edges do not halo.
const BOKEH: BokehOptions = BokehOptions {
    focus: 0.7,
    kernel: 25,
    sigma: 0.0,
    feather: 0.1,
};

fn busy() -> JsError {
    JsError::new("a frame is already running on this network; await it first")
}

fn photo(rgba: &[u8], width: u32, height: u32) -> Result<Tensor, JsError> {
    image_io::photo_from_rgba(
        rgba,
        Size::new(width as usize, height as usize),
        "the image",
    )
    .map_err(js)
}
