//! The content of one output file, as the report hands it to the writers
//! ([`crate::publish`] and the sweep's).

use std::io;

/// What goes into one output file: bytes, or a function that writes it
/// into a buffered file (large files are never held as one string).
pub enum Content<'a> {
    /// The whole file.
    Bytes(Vec<u8>),
    /// Writes the file.
    Stream(Box<WriteFn<'a>>),
}

/// A function that writes a file's content.
pub type WriteFn<'a> = dyn Fn(&mut dyn io::Write) -> io::Result<()> + 'a;

impl Content<'_> {
    /// Writes the content into `w`.
    pub fn write_to(&self, w: &mut dyn io::Write) -> io::Result<()> {
        match self {
            Content::Bytes(b) => w.write_all(b),
            Content::Stream(f) => f(w),
        }
    }
}
