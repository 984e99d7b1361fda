//! A 256-colour palette for a whole animation, by median cut over all its frames' pixels.

use super::image::Image;

/// Bits kept per channel when counting colours (5: a 32x32x32 histogram).
const BITS: u32 = 5;
/// Histogram cells per channel.
const LEVELS: usize = 1 << BITS;

/// A colour table of at most 256 entries and the map from any pixel to its entry.
pub(crate) struct Palette {
    /// Entries as `[r, g, b, r, g, b, ...]`.
    pub(crate) rgb: Vec<u8>,
    /// Per histogram cell, its palette index.
    index: Vec<u8>,
}

/// Histogram cell of an `[r, g, b]` pixel.
fn cell(p: &[u8]) -> usize {
    let q = |c: u8| usize::from(c >> (8 - BITS));
    (q(p[0]) * LEVELS + q(p[1])) * LEVELS + q(p[2])
}

/// A cell's quantised channel `ch` (0 r, 1 g, 2 b).
fn channel(cell: usize, ch: usize) -> usize {
    (cell >> (BITS as usize * (2 - ch))) & (LEVELS - 1)
}

impl Palette {
    /// The palette of the colours used in `frames`: the histogram's occupied cells are split
    /// into at most 256 boxes, each time cutting the box of widest range times pixel count
    /// at its median along its widest channel; each box's entry is its pixels' mean colour.
    pub(crate) fn median_cut(frames: &[Image]) -> Self {
        let mut counts = vec![0u32; LEVELS * LEVELS * LEVELS];
        let mut sums = vec![[0u64; 3]; LEVELS * LEVELS * LEVELS];
        for p in frames.iter().flat_map(|f| f.rgb.chunks_exact(3)) {
            let c = cell(p);
            counts[c] = counts[c].saturating_add(1);
            for ch in 0..3 {
                sums[c][ch] += u64::from(p[ch]);
            }
        }
        let occupied: Vec<usize> = (0..counts.len()).filter(|&c| counts[c] > 0).collect();
        let mut boxes: Vec<Vec<usize>> = if occupied.is_empty() {
            Vec::new()
        } else {
            vec![occupied]
        };
        while boxes.len() < 256 {
            // The box most worth splitting: widest channel range, weighted by pixels.
            let best = boxes
                .iter()
                .enumerate()
                .filter(|(_, b)| b.len() > 1)
                .map(|(i, b)| {
                    let (ch, range) = widest(b);
                    let pixels: u64 = b.iter().map(|&c| u64::from(counts[c])).sum();
                    (i, ch, range as u64 * pixels)
                })
                .max_by_key(|&(i, _, score)| (score, std::cmp::Reverse(i)));
            let Some((i, ch, _)) = best else { break };
            let mut b = std::mem::take(&mut boxes[i]);
            b.sort_unstable_by_key(|&c| (channel(c, ch), c));
            let total: u64 = b.iter().map(|&c| u64::from(counts[c])).sum();
            let mut seen = 0u64;
            let mut split = b.len() - 1;
            for (k, &c) in b.iter().enumerate() {
                seen += u64::from(counts[c]);
                if 2 * seen >= total {
                    split = k + 1;
                    break;
                }
            }
            let split = split.clamp(1, b.len() - 1);
            let upper = b.split_off(split);
            boxes[i] = b;
            boxes.push(upper);
        }
        let mut rgb = Vec::with_capacity(3 * boxes.len().max(1));
        let mut index = vec![0u8; counts.len()];
        for (k, b) in boxes.iter().enumerate() {
            let n: u64 = b.iter().map(|&c| u64::from(counts[c])).sum();
            let mut total = [0u64; 3];
            for &c in b {
                index[c] = k as u8;
                for (t, s) in total.iter_mut().zip(sums[c]) {
                    *t += s;
                }
            }
            rgb.extend(total.map(|s| ((s + n / 2) / n.max(1)) as u8));
        }
        if rgb.is_empty() {
            rgb.extend([0, 0, 0]);
        }
        Self { rgb, index }
    }

    /// `image`'s pixels as palette indices.
    pub(crate) fn map(&self, image: &Image) -> Vec<u8> {
        image
            .rgb
            .chunks_exact(3)
            .map(|p| self.index[cell(p)])
            .collect()
    }
}

/// The channel over which the cells of `b` spread widest, and that spread.
fn widest(b: &[usize]) -> (usize, usize) {
    (0..3)
        .map(|ch| {
            let (lo, hi) = b.iter().fold((usize::MAX, 0), |(lo, hi), &c| {
                let v = channel(c, ch);
                (lo.min(v), hi.max(v))
            });
            (ch, hi - lo)
        })
        .max_by_key(|&(ch, range)| (range, std::cmp::Reverse(ch)))
        .unwrap_or((0, 0))
}
