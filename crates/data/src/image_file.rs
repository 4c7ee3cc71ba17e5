//! Whether a JPEG or PNG file is whole, checked on its bytes before it is decoded.
//!
//! Image decoders are lenient with a file that stops early: the JPEG decoder fills the rows it
//! never received and returns an image, so a truncated frame (a copy cut short, a camera that
//! stopped mid-write) would become a pose with no warning. [`check_complete`] walks the file's
//! structure instead — a JPEG's marker segments and entropy-coded scans up to its end-of-image
//! marker, a PNG's chunks up to `IEND` — and says where it stops. It does not decode anything
//! and does not check the compressed data itself (the decoders check PNG's CRCs and zlib
//! checksums and refuse a JPEG scan they cannot parse).

/// The image formats [`check_complete`] knows, from the file's first bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ImageKind {
    Jpeg,
    Png,
    /// Anything else: left to the decoder.
    Other,
}

const PNG_SIGNATURE: &[u8; 8] = b"\x89PNG\r\n\x1a\n";

/// The format of an image file by its magic bytes.
pub fn kind(bytes: &[u8]) -> ImageKind {
    if bytes.starts_with(&[0xff, 0xd8]) {
        ImageKind::Jpeg
    } else if bytes.starts_with(PNG_SIGNATURE) {
        ImageKind::Png
    } else {
        ImageKind::Other
    }
}

/// `Ok` when a JPEG reaches its end-of-image marker (`FF D9`) through whole segments with at
/// least one scan, or a PNG reaches its `IEND` chunk through whole chunks starting with
/// `IHDR` and holding `IDAT`; the error says what is missing and at which byte the file ends.
/// Bytes after the end marker are allowed (some cameras pad files). Other formats are `Ok`.
pub fn check_complete(bytes: &[u8]) -> Result<(), String> {
    match kind(bytes) {
        ImageKind::Jpeg => check_jpeg(bytes),
        ImageKind::Png => check_png(bytes),
        ImageKind::Other => Ok(()),
    }
}

fn check_jpeg(b: &[u8]) -> Result<(), String> {
    let n = b.len();
    let cut = |what: &str| {
        Err(format!(
            "truncated JPEG: the file ends ({n} bytes) {what}, before its end-of-image marker"
        ))
    };
    let mut i = 2; // after SOI
    let mut scans = 0usize;
    loop {
        // A marker: 0xFF, any fill 0xFF bytes, then the marker code.
        if i >= n {
            return cut("between segments");
        }
        if b[i] != 0xff {
            return Err(format!(
                "corrupt JPEG: byte {i} is {:#04x} where a marker (0xff) should start",
                b[i]
            ));
        }
        while i < n && b[i] == 0xff {
            i += 1;
        }
        if i >= n {
            return cut("inside a marker");
        }
        let code = b[i];
        i += 1;
        match code {
            0xd9 if scans > 0 => return Ok(()),
            0xd9 => return Err("corrupt JPEG: it ends before any image data (no scan)".into()),
            // Standalone markers: restart markers, TEM, and a stray SOI.
            0xd0..=0xd7 | 0x01 | 0xd8 => continue,
            _ => {}
        }
        if i + 2 > n {
            return cut("inside a segment's length");
        }
        let len = usize::from(u16::from_be_bytes([b[i], b[i + 1]]));
        if len < 2 {
            return Err(format!(
                "corrupt JPEG: the segment of marker {code:#04x} at byte {} has length {len}",
                i - 2
            ));
        }
        if i + len > n {
            return cut(&format!(
                "inside the segment of marker {code:#04x} at byte {} ({len} bytes long)",
                i - 2
            ));
        }
        i += len;
        if code == 0xda {
            // Entropy-coded data until the next marker: 0xFF followed by neither a stuffed
            // zero nor a restart marker.
            scans += 1;
            loop {
                match b[i..].iter().position(|&x| x == 0xff) {
                    None => return cut(&format!("inside scan {scans}")),
                    Some(k) => {
                        i += k;
                        match b.get(i + 1) {
                            None => return cut(&format!("inside scan {scans}")),
                            Some(0x00) | Some(0xd0..=0xd7) => i += 2,
                            // Fill bytes before a marker: the marker loop skips them.
                            Some(_) => break,
                        }
                    }
                }
            }
        }
    }
}

fn check_png(b: &[u8]) -> Result<(), String> {
    let n = b.len();
    let mut i = PNG_SIGNATURE.len();
    let mut first = true;
    let mut idat = false;
    loop {
        if i + 8 > n {
            return Err(format!(
                "truncated PNG: the file ends ({n} bytes) before its IEND chunk{}",
                if i < n { ", inside a chunk header" } else { "" }
            ));
        }
        let len = u32::from_be_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]) as usize;
        let kind = &b[i + 4..i + 8];
        let name = String::from_utf8_lossy(kind).into_owned();
        if !kind.iter().all(u8::is_ascii_alphabetic) {
            return Err(format!(
                "corrupt PNG: the chunk at byte {i} has type {kind:02x?}, not letters"
            ));
        }
        if first && kind != b"IHDR" {
            return Err(format!("corrupt PNG: the first chunk is {name}, not IHDR"));
        }
        first = false;
        // Type, data and CRC after the length.
        let end = (i + 8)
            .checked_add(len)
            .and_then(|e| e.checked_add(4))
            .filter(|&e| e <= n);
        let Some(end) = end else {
            return Err(format!(
                "truncated PNG: the file ends ({n} bytes) inside its {name} chunk at byte {i} \
                 ({len} bytes of data), before its IEND chunk"
            ));
        };
        idat |= kind == b"IDAT";
        if kind == b"IEND" {
            return if idat {
                Ok(())
            } else {
                Err("corrupt PNG: it has no image data (no IDAT chunk)".into())
            };
        }
        i = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn png() -> Vec<u8> {
        let img = image::RgbImage::from_fn(16, 12, |x, y| image::Rgb([x as u8 * 9, y as u8, 7]));
        let mut out = Vec::new();
        img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
            .unwrap();
        out
    }

    fn jpeg(dense: bool) -> Vec<u8> {
        let img = image::RgbImage::from_fn(64, 48, |x, y| {
            image::Rgb([(x * 4) as u8, (y * 5) as u8, ((x ^ y) * 3) as u8])
        });
        let mut out = Vec::new();
        let mut enc = image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90);
        if dense {
            enc.set_pixel_density(image::codecs::jpeg::PixelDensity::dpi(300));
        }
        enc.encode_image(&img).unwrap();
        out
    }

    #[test]
    fn whole_files_pass_and_cut_ones_say_where_they_end() {
        for bytes in [png(), jpeg(false), jpeg(true)] {
            check_complete(&bytes).unwrap();
            // Padding after the end marker is allowed.
            let mut padded = bytes.clone();
            padded.extend_from_slice(&[0; 16]);
            check_complete(&padded).unwrap();
            // Cut anywhere after the magic: refused, the length said.
            for keep in [bytes.len() - 1, bytes.len() - 2, bytes.len() * 2 / 3, 20, 9] {
                let e = check_complete(&bytes[..keep]).unwrap_err();
                assert!(
                    e.contains("truncated") || e.contains("corrupt"),
                    "{keep}: {e}"
                );
                if e.contains("truncated") {
                    assert!(e.contains(&format!("({keep} bytes)")), "{e}");
                }
            }
        }
        let e = check_complete(&png()[..png().len() - 12]).unwrap_err();
        assert!(e.starts_with("truncated PNG") && e.contains("IEND"), "{e}");
        let j = jpeg(false);
        let e = check_complete(&j[..j.len() / 2]).unwrap_err();
        assert!(
            e.contains("truncated JPEG") && e.contains("inside scan 1"),
            "{e}"
        );
    }

    #[test]
    fn the_decoder_alone_accepts_a_cut_jpeg() {
        // Why the check exists: half a JPEG decodes to an image without an error.
        let j = jpeg(false);
        let half = &j[..j.len() * 3 / 4];
        assert!(image::load_from_memory(half).is_ok());
        assert!(check_complete(half).is_err());
    }

    #[test]
    fn broken_structure_is_named_and_other_formats_pass() {
        let mut p = png();
        p[12..16].copy_from_slice(b"IxDR");
        let e = check_complete(&p).unwrap_err();
        assert!(e.contains("first chunk is IxDR"), "{e}");
        let mut p = png();
        p[13] = b'1';
        assert!(check_complete(&p).unwrap_err().contains("not letters"));
        let mut j = jpeg(false);
        j[2] = 0x00;
        assert!(check_complete(&j).unwrap_err().contains("byte 2"));
        assert_eq!(kind(b"GIF89a"), ImageKind::Other);
        check_complete(b"not an image").unwrap();
        check_complete(b"").unwrap();
    }
}
