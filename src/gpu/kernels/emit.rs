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

    /// The bindings of a kernel: `p: Params` at binding 0, then each `(name, element type)`
    /// of `reads` as a read-only storage array, then `out` read-write, and a blank line.
    pub fn bindings(&mut self, reads: &[(&str, &str)], (out, out_ty): (&str, &str)) {
        self.line("@group(0) @binding(0) var<uniform> p: Params;");
        for (i, (name, ty)) in reads.iter().enumerate() {
            self.line(&format!(
                "@group(0) @binding({}) var<storage, read> {name}: array<{ty}>;",
                i + 1
            ));
        }
        self.line(&format!(
            "@group(0) @binding({}) var<storage, read_write> {out}: array<{out_ty}>;\n",
            reads.len() + 1
        ));
    }

    /// The text written.
    pub fn finish(self) -> String {
        self.0
    }
}
