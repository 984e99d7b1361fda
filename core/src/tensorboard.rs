//! A TensorBoard event-file writer for scalars.
//!
//! The format: a file of TFRecords (`u64` length, masked CRC-32C of the length, payload, masked
//! CRC-32C of the payload), each payload an `Event` protocol buffer. The first event carries
//! `file_version = "brain.Event:2"`; every other event carries a `Summary` of `simple_value`s.
//! Only the handful of protobuf fields TensorBoard needs for scalars are encoded, by hand.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

const CRC32C_POLY: u32 = 0x82F6_3B78;

fn crc32c_table() -> [u32; 256] {
    let mut table = [0u32; 256];
    for (i, slot) in table.iter_mut().enumerate() {
        let mut c = i as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                (c >> 1) ^ CRC32C_POLY
            } else {
                c >> 1
            };
        }
        *slot = c;
    }
    table
}

/// CRC-32C (Castagnoli) of `data`.
#[must_use]
pub fn crc32c(data: &[u8]) -> u32 {
    static TABLE: std::sync::OnceLock<[u32; 256]> = std::sync::OnceLock::new();
    let table = TABLE.get_or_init(crc32c_table);
    let mut crc = !0u32;
    for b in data {
        crc = table[((crc ^ u32::from(*b)) & 0xff) as usize] ^ (crc >> 8);
    }
    !crc
}

fn masked_crc(data: &[u8]) -> u32 {
    let c = crc32c(data);
    (c.rotate_right(15)).wrapping_add(0xa282_ead8)
}

fn varint(out: &mut Vec<u8>, mut v: u64) {
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return;
        }
        out.push(byte | 0x80);
    }
}

fn len_delimited(out: &mut Vec<u8>, tag: u8, payload: &[u8]) {
    out.push(tag);
    varint(out, payload.len() as u64);
    out.extend_from_slice(payload);
}

fn event_header(out: &mut Vec<u8>, wall_time: f64, step: i64) {
    out.push(0x09); // field 1 (wall_time), fixed64
    out.extend_from_slice(&wall_time.to_le_bytes());
    out.push(0x10); // field 2 (step), varint
    varint(out, step as u64);
}

/// Writes scalars to a TensorBoard event file in a run directory.
pub struct EventWriter {
    path: PathBuf,
    file: BufWriter<File>,
}

impl EventWriter {
    /// Creates a new event file in `dir` (a resumed run gets a second file; TensorBoard reads both).
    pub fn create(dir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(dir)?;
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        let path = dir.join(format!(
            "events.out.tfevents.{}.zoo.{}",
            now.as_secs(),
            std::process::id()
        ));
        let file = BufWriter::new(File::create(&path)?);
        let mut w = Self { path, file };
        let mut ev = Vec::new();
        event_header(&mut ev, now.as_secs_f64(), 0);
        len_delimited(&mut ev, 0x1a, b"brain.Event:2"); // field 3 (file_version)
        w.record(&ev)?;
        w.file.flush()?;
        Ok(w)
    }

    /// The file being written.
    #[must_use]
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn record(&mut self, payload: &[u8]) -> std::io::Result<()> {
        let len = (payload.len() as u64).to_le_bytes();
        self.file.write_all(&len)?;
        self.file.write_all(&masked_crc(&len).to_le_bytes())?;
        self.file.write_all(payload)?;
        self.file.write_all(&masked_crc(payload).to_le_bytes())
    }

    /// Writes one event holding `scalars` (tag, value) at `step`, then flushes.
    pub fn scalars<'a>(
        &mut self,
        step: i64,
        scalars: impl IntoIterator<Item = (&'a str, f32)>,
    ) -> std::io::Result<()> {
        let wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default()
            .as_secs_f64();
        let mut summary = Vec::new();
        for (tag, value) in scalars {
            let mut v = Vec::new();
            len_delimited(&mut v, 0x0a, tag.as_bytes()); // Value.tag
            v.push(0x15); // Value.simple_value, fixed32
            v.extend_from_slice(&value.to_le_bytes());
            len_delimited(&mut summary, 0x0a, &v); // Summary.value
        }
        let mut ev = Vec::new();
        event_header(&mut ev, wall, step);
        len_delimited(&mut ev, 0x2a, &summary); // field 5 (summary)
        self.record(&ev)?;
        self.file.flush()
    }
}

/// Reads back the scalars of an event file written by [`EventWriter`]: `(step, tag, value)`.
/// Checks every CRC; used by tests and `zoo` itself to verify what it wrote.
pub fn read_scalars(path: &Path) -> Result<Vec<(i64, String, f32)>, String> {
    let data = std::fs::read(path).map_err(|e| e.to_string())?;
    let mut out = Vec::new();
    let mut pos = 0;
    while pos < data.len() {
        let rd = |a: usize, b: usize| data.get(a..b).ok_or_else(|| "truncated record".to_string());
        let len_b = rd(pos, pos + 8)?;
        let len = u64::from_le_bytes(len_b.try_into().expect("8")) as usize;
        if u32::from_le_bytes(rd(pos + 8, pos + 12)?.try_into().expect("4")) != masked_crc(len_b) {
            return Err(format!("bad length CRC at byte {pos}"));
        }
        let payload = rd(pos + 12, pos + 12 + len)?;
        if u32::from_le_bytes(rd(pos + 12 + len, pos + 16 + len)?.try_into().expect("4"))
            != masked_crc(payload)
        {
            return Err(format!("bad payload CRC at byte {pos}"));
        }
        parse_event(payload, &mut out)?;
        pos += 16 + len;
    }
    Ok(out)
}

fn read_varint(b: &[u8], pos: &mut usize) -> Result<u64, String> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *b.get(*pos).ok_or("truncated varint")?;
        *pos += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err("varint too long".into())
}

/// Iterates over (field, wire type, payload-or-value) of a protobuf message.
/// A decoded protobuf field: number, payload bytes, varint value.
type Field<'a> = (u64, &'a [u8], u64);

fn fields(b: &[u8]) -> Result<Vec<Field<'_>>, String> {
    let mut pos = 0;
    let mut out = Vec::new();
    while pos < b.len() {
        let key = read_varint(b, &mut pos)?;
        let (field, wire) = (key >> 3, key & 7);
        match wire {
            0 => {
                let v = read_varint(b, &mut pos)?;
                out.push((field, &b[0..0], v));
            }
            1 => {
                out.push((field, b.get(pos..pos + 8).ok_or("truncated")?, 0));
                pos += 8;
            }
            2 => {
                let n = read_varint(b, &mut pos)? as usize;
                out.push((field, b.get(pos..pos + n).ok_or("truncated")?, 0));
                pos += n;
            }
            5 => {
                out.push((field, b.get(pos..pos + 4).ok_or("truncated")?, 0));
                pos += 4;
            }
            w => return Err(format!("unsupported wire type {w}")),
        }
    }
    Ok(out)
}

fn parse_event(b: &[u8], out: &mut Vec<(i64, String, f32)>) -> Result<(), String> {
    let fs = fields(b)?;
    let step = fs.iter().find(|f| f.0 == 2).map_or(0, |f| f.2 as i64);
    for (_, summary, _) in fs.iter().filter(|f| f.0 == 5) {
        for (_, value, _) in fields(summary)?.iter().filter(|f| f.0 == 1) {
            let vf = fields(value)?;
            let tag = vf
                .iter()
                .find(|f| f.0 == 1)
                .map(|f| String::from_utf8_lossy(f.1).into_owned())
                .unwrap_or_default();
            let v = vf.iter().find(|f| f.0 == 2).map_or(f32::NAN, |f| {
                f32::from_le_bytes(f.1.try_into().unwrap_or([0; 4]))
            });
            out.push((step, tag, v));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_check_value() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn roundtrip() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = EventWriter::create(dir.path()).unwrap();
        w.scalars(3, [("losses/policy", 0.25), ("charts/return", -1.5)])
            .unwrap();
        w.scalars(4, [("losses/policy", 0.5)]).unwrap();
        let got = read_scalars(w.path()).unwrap();
        assert_eq!(
            got,
            vec![
                (3, "losses/policy".into(), 0.25),
                (3, "charts/return".into(), -1.5),
                (4, "losses/policy".into(), 0.5)
            ]
        );
    }
}
