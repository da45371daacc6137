//! `format=npz`: the trajectory as a numpy archive, as `numpy.savez`
//! writes one: a zip (entries stored) of `.npy` files, one little-endian
//! `float64` array of shape `(n,)` per column, named by the column
//! (`t.npy`, `x.npy`, `alpha_BL.npy`, ...; characters other than ASCII
//! letters, digits and `_` become `_`), and `metadata.npy`, a 0-d unicode
//! array holding a JSON document: `columns` (name, unit, array key),
//! `rate_hz`, `sample_interval`, `period`, `strides`, `grid`, `loop`,
//! `wrap_interval`, `stride_displacement`, `scaled`, `time_unit`,
//! `gait`, `orbit_id`, `model_id` and `events`.
//!
//! `np.load(f)` reads it without `allow_pickle`:
//! `z["t"]`, `json.loads(str(z["metadata"]))`.
//!
//! The `.npy` headers are written here: the NPY format 1.0 is a 10-byte
//! preamble and a Python dict literal padded to 64 bytes, and the Rust npy
//! writers on crates.io do not fit (`ndarray-npy` wants `ndarray` arrays
//! and has no unicode scalars; `npyz` is a reader-writer framework for far
//! more than one dtype); the zip container is the `zip` crate.

use std::io::{Cursor, Write};

use zip::write::SimpleFileOptions;
use zip::{CompressionMethod, ZipWriter};

use super::{Provenance, Whole};

/// The `.npy` file of `header_dict` and `data`: magic, version 1.0, the
/// header length (u16, little endian), the dict padded with spaces and
/// ended by a newline so that the data starts at a multiple of 64 bytes.
fn npy(descr: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}");
    // 6 magic bytes, 2 version bytes, 2 length bytes, then the header.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat(unpadded.next_multiple_of(64) - unpadded));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// A 1-d `<f8` array.
pub fn npy_f64(values: impl ExactSizeIterator<Item = f64>) -> Vec<u8> {
    let shape = format!("({},)", values.len());
    let mut data = Vec::with_capacity(values.len() * 8);
    for v in values {
        data.extend_from_slice(&v.to_le_bytes());
    }
    npy("<f8", &shape, &data)
}

/// A 0-d unicode array (`<U{n}`: UTF-32, little endian) holding `text`.
pub fn npy_str(text: &str) -> Vec<u8> {
    let chars: Vec<char> = text.chars().collect();
    let mut data = Vec::with_capacity(chars.len() * 4);
    for c in &chars {
        data.extend_from_slice(&(*c as u32).to_le_bytes());
    }
    npy(&format!("<U{}", chars.len().max(1)), "()", &data)
}

/// The archive key of a column name: ASCII letters, digits and `_` kept,
/// anything else `_`.
pub fn key(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' })
        .collect()
}

/// The metadata document of `metadata.npy`.
pub fn metadata(whole: &Whole, provenance: &Provenance) -> serde_json::Value {
    let m = &whole.meta;
    let columns: Vec<_> = m
        .columns
        .iter()
        .map(|c| serde_json::json!({"name": c.name, "unit": c.unit, "key": key(&c.name)}))
        .collect();
    serde_json::json!({
        "format": "gaitd trajectory npz 1",
        "columns": columns,
        "samples": whole.samples.len(),
        "rate_hz": m.rate_hz,
        "sample_interval": m.sample_interval,
        "strides": m.strides,
        "grid": m.grid,
        "loop": m.looped,
        "wrap_interval": m.wrap_interval,
        "period": m.period,
        "stride_displacement": m.stride_displacement,
        "scaled": m.scaled,
        "time_unit": m.time_unit(),
        "gait": provenance.gait,
        "orbit_id": provenance.orbit_id,
        "model_id": provenance.model_id,
        "events": m.events,
    })
}

/// The archive.
pub fn render(whole: &Whole, provenance: &Provenance) -> Vec<u8> {
    let n = whole.samples.len();
    let mut zip = ZipWriter::new(Cursor::new(Vec::with_capacity(
        whole.meta.columns.len() * (n * 8 + 200) + 4096,
    )));
    // Stored, as numpy.savez; a fixed timestamp (1980-01-01) so that the
    // same inputs give the same bytes (the strong ETag).
    let options = SimpleFileOptions::default()
        .compression_method(CompressionMethod::Stored)
        .last_modified_time(zip::DateTime::default());
    let mut entry = |name: &str, bytes: &[u8]| -> zip::result::ZipResult<()> {
        zip.start_file(format!("{name}.npy"), options)?;
        zip.write_all(bytes)?;
        Ok(())
    };
    let result = (|| {
        for (i, c) in whole.meta.columns.iter().enumerate() {
            entry(&key(&c.name), &npy_f64(whole.column(i).collect::<Vec<_>>().into_iter()))?;
        }
        entry("metadata", &npy_str(&metadata(whole, provenance).to_string()))
    })();
    // Writing to memory cannot fail.
    result.expect("a zip in memory");
    zip.finish().expect("a zip in memory").into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_headers_are_padded_to_64_bytes() {
        for n in [0usize, 1, 9, 10_000] {
            let file = npy_f64((0..n).map(|i| i as f64));
            let header = u16::from_le_bytes([file[8], file[9]]) as usize;
            assert_eq!((10 + header) % 64, 0);
            assert_eq!(file.len(), 10 + header + 8 * n);
            let text = std::str::from_utf8(&file[10..10 + header]).unwrap();
            assert!(
                text.ends_with('\n') && text.contains(&format!("'shape': ({n},)")),
                "{text}"
            );
        }
        let s = npy_str("é");
        let header = u16::from_le_bytes([s[8], s[9]]) as usize;
        assert_eq!(&s[10 + header..], &0xe9u32.to_le_bytes());
        assert_eq!(key("foot_x_BL"), "foot_x_BL");
        assert_eq!(key("a.b c"), "a_b_c");
    }
}
