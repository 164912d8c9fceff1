//! GPU-side failures as errors, not panics: work runs inside validation and out-of-memory
//! error scopes, whatever escapes them is recorded instead of wgpu's default panicking
//! handler, and a lost device turns every later frame into an error.

use std::sync::{Arc, Mutex};

use crate::error::{Error, Result};

/// The first error a device reported outside any scope, or its loss; shared by a context
/// and the graphs made on it.
#[derive(Clone, Debug, Default)]
pub struct DeviceHealth(Arc<Mutex<Option<String>>>);

impl DeviceHealth {
    /// Installs the recorders on `device`: the uncaptured-error handler and the device-lost
    /// callback (which replace wgpu's defaults, the first of which panics).
    pub fn watch(device: &wgpu::Device) -> Self {
        let health = DeviceHealth::default();
        let slot = health.0.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
            s.get_or_insert_with(|| {
                format!("the GPU reported an error: {}", one_line(&e.to_string()))
            });
        }));
        let slot = health.0.clone();
        device.set_device_lost_callback(move |reason, message| {
            let mut s = slot.lock().unwrap_or_else(|p| p.into_inner());
            s.get_or_insert_with(|| {
                format!(
                    "the GPU device was lost ({reason:?}): {}",
                    one_line(&message)
                )
            });
        });
        health
    }

    /// Fails with what was recorded, if anything.
    pub fn check(&self) -> Result<()> {
        match &*self.0.lock().unwrap_or_else(|p| p.into_inner()) {
            Some(m) => Err(Error::Gpu(m.clone())),
            None => Ok(()),
        }
    }
}

/// wgpu's messages span lines (the error, then its sources).
fn one_line(s: &str) -> String {
    s.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
}

/// Runs `f` inside validation and out-of-memory error scopes of `device`: an error the GPU
/// reports becomes [`Error::Gpu`] beginning with `what`.
pub fn scoped<T>(device: &wgpu::Device, what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    pollster::block_on(scoped_async(device, what, f))
}

/// [`scoped`] without blocking on the scopes' results (the browser answers them only from
/// its event loop).
pub async fn scoped_async<T>(
    device: &wgpu::Device,
    what: &str,
    f: impl FnOnce() -> Result<T>,
) -> Result<T> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let result = f();
    let v = validation.pop().await;
    let o = oom.pop().await;
    if let Some(e) = v {
        return Err(Error::Gpu(format!(
            "{what}: the GPU reported a validation error: {}",
            one_line(&e.to_string())
        )));
    }
    if let Some(e) = o {
        return Err(Error::Gpu(format!(
            "{what}: the GPU ran out of memory: {}",
            one_line(&e.to_string())
        )));
    }
    result
}
