//! Documents (JSON) on fixed-size samples: a document travels as numbered chunks and is put back
//! together on the other side. Fixed-size samples live in static shared memory, which a subscriber
//! maps when it connects; a slice service's memory grows by reallocation and is mapped on first
//! receipt, so a document sent just before its publisher exits could be lost.

use std::collections::BTreeMap;

use iceoryx2::prelude::*;

/// Bytes of a document one chunk carries.
pub const CHUNK_BYTES: usize = 2048;

/// One piece of a document sent by `sender` (an agent's index, or the coordinator).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
#[type_name("kestrel::DocumentChunk")]
pub struct DocumentChunk {
    pub sender: u32,
    /// This chunk's place, 0-based, among `count`.
    pub index: u32,
    pub count: u32,
    /// Bytes used of `bytes`.
    pub len: u32,
    pub bytes: [u8; CHUNK_BYTES],
}

/// `document` cut into chunks (an empty document is one empty chunk).
pub fn chunks(sender: u32, document: &[u8]) -> Vec<DocumentChunk> {
    let pieces: Vec<&[u8]> = if document.is_empty() {
        vec![&[]]
    } else {
        document.chunks(CHUNK_BYTES).collect()
    };
    let count = pieces.len() as u32;
    pieces
        .iter()
        .enumerate()
        .map(|(i, piece)| {
            let mut bytes = [0; CHUNK_BYTES];
            bytes[..piece.len()].copy_from_slice(piece);
            DocumentChunk {
                sender,
                index: i as u32,
                count,
                len: piece.len() as u32,
                bytes,
            }
        })
        .collect()
}

/// Puts documents back together from their chunks, per sender (chunks of one sender arrive in
/// order; a chunk numbered 0 starts a new document).
#[derive(Debug, Default)]
pub struct Assembler {
    partial: BTreeMap<u32, Vec<u8>>,
}

impl Assembler {
    /// Takes one chunk; returns the sender and its document when this chunk completes one.
    pub fn push(&mut self, chunk: &DocumentChunk) -> Option<(u32, Vec<u8>)> {
        let len = (chunk.len as usize).min(CHUNK_BYTES);
        let piece = &chunk.bytes[..len];
        if chunk.index == 0 {
            self.partial.insert(chunk.sender, Vec::new());
        }
        let document = self.partial.get_mut(&chunk.sender)?;
        document.extend_from_slice(piece);
        if chunk.index + 1 >= chunk.count {
            return self
                .partial
                .remove(&chunk.sender)
                .map(|d| (chunk.sender, d));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn documents_of_every_size_come_back_whole_even_interleaved() {
        let sizes = [
            0,
            1,
            CHUNK_BYTES - 1,
            CHUNK_BYTES,
            CHUNK_BYTES + 1,
            5 * CHUNK_BYTES + 7,
        ];
        let documents: Vec<Vec<u8>> = sizes
            .iter()
            .map(|&n| (0..n).map(|i| (i * 7 % 251) as u8).collect())
            .collect();
        let streams: Vec<Vec<DocumentChunk>> = documents
            .iter()
            .enumerate()
            .map(|(s, d)| chunks(s as u32, d))
            .collect();
        for (s, d) in streams.iter().zip(&sizes) {
            assert_eq!(s.len(), d.div_ceil(CHUNK_BYTES).max(1));
        }
        // Round-robin across senders: each sender's chunks stay in order.
        let mut assembler = Assembler::default();
        let mut back = vec![None; documents.len()];
        let longest = streams.iter().map(Vec::len).max().unwrap_or(0);
        for k in 0..longest {
            for s in &streams {
                if let Some(c) = s.get(k)
                    && let Some((sender, d)) = assembler.push(c)
                {
                    back[sender as usize] = Some(d);
                }
            }
        }
        for (d, b) in documents.iter().zip(&back) {
            assert_eq!(Some(d), b.as_ref());
        }
    }

    #[test]
    fn a_document_cut_short_is_dropped_when_the_next_one_starts() {
        let mut assembler = Assembler::default();
        let long = chunks(3, &[1; 3 * CHUNK_BYTES]);
        assert_eq!(assembler.push(&long[0]), None);
        let short = chunks(3, b"{}");
        assert_eq!(assembler.push(&short[0]), Some((3, b"{}".to_vec())));
        assert_eq!(
            assembler.push(&long[2]),
            None,
            "a stray end completes nothing"
        );
    }
}
