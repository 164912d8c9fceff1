//! The text buffer the kernel generators write their WGSL into, a line at a time.

/// WGSL being written.
#[derive(Default)]
pub(super) struct Wgsl(String);

impl Wgsl {
    /// Appends `text` and a newline.
    pub fn line(&mut self, text: &str) {
        self.0.push_str(text);
        self.0.push('\n');
    }

    /// The text written.
    pub fn finish(self) -> String {
        self.0
    }
}
