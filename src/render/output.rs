//! Image files: 8-bit greyscale PNG with the resolution recorded (pHYs), optional 1-bit black
//! and white, white or transparent background; SVG (vector drawings, or a raster image
//! embedded at its true size); atomic writes.
//!
//! Every encoder here is deterministic: the same image and options give the same bytes (fixed
//! compression level and filter, no time stamps; the text chunks hold only what the caller
//! passes).

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::ToneImage;
use super::camera::MM_PER_INCH;

/// What is drawn where there is no object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Background {
    #[default]
    White,
    Transparent,
}

impl Background {
    /// Parse `white` or `transparent`.
    pub fn parse(s: &str) -> Option<Background> {
        match s.trim().to_ascii_lowercase().as_str() {
            "white" => Some(Background::White),
            "transparent" | "none" => Some(Background::Transparent),
            _ => None,
        }
    }
}

/// 1-bit black and white output.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bilevel {
    /// 8-bit grey (no reduction).
    #[default]
    Off,
    /// Black below tone 0.5, white above: for line drawings, hatching and stippling.
    Threshold,
    /// Floyd–Steinberg error diffusion (serpentine scan): for shaded tones.
    Dither,
}

/// Options of [`encode_png`].
#[derive(Debug, Clone, PartialEq)]
pub struct PngOptions {
    /// Resolution recorded in the pHYs chunk (dots per inch).
    pub dpi: f64,
    pub background: Background,
    pub bilevel: Bilevel,
    /// `tEXt` chunks (keyword, text) written before the image data, in this order.
    pub text: Vec<(String, String)>,
}

/// Errors of image output.
#[derive(Debug, Error)]
pub enum OutputError {
    #[error("a 1-bit black and white image has no transparency: use a white background")]
    BilevelTransparent,
    #[error("the resolution must be a positive number of dpi, got {0}")]
    BadDpi(f64),
    #[error("PNG encoding failed: {0}")]
    Png(#[from] png::EncodingError),
    #[error("cannot write {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Pixels per metre for the pHYs chunk.
pub fn pixels_per_metre(dpi: f64) -> u32 {
    (dpi / MM_PER_INCH * 1000.0)
        .round()
        .clamp(1.0, u32::MAX as f64) as u32
}

/// 8-bit grey values of a tone image: `round(255 · tone)`, background white (255).
pub fn grey_bytes(image: &ToneImage) -> Vec<u8> {
    image
        .tone
        .iter()
        .map(|&t| {
            if t.is_nan() {
                255
            } else {
                (t.clamp(0.0, 1.0) * 255.0).round() as u8
            }
        })
        .collect()
}

/// Reduce grey values to black (false) and white (true).
pub fn bilevel_bits(grey: &[u8], width: u32, height: u32, mode: Bilevel) -> Vec<bool> {
    let (w, h) = (width as usize, height as usize);
    match mode {
        Bilevel::Off | Bilevel::Threshold => grey.iter().map(|&g| g >= 128).collect(),
        Bilevel::Dither => {
            let mut err: Vec<f32> = grey.iter().map(|&g| g as f32).collect();
            let mut out = vec![false; w * h];
            for y in 0..h {
                let forward = y % 2 == 0;
                for k in 0..w {
                    let x = if forward { k } else { w - 1 - k };
                    let i = y * w + x;
                    let old = err[i];
                    let white = old >= 127.5;
                    out[i] = white;
                    let e = old - if white { 255.0 } else { 0.0 };
                    let ahead = |dx: isize| -> Option<usize> {
                        let nx = x as isize + if forward { dx } else { -dx };
                        (0..w as isize).contains(&nx).then_some(nx as usize)
                    };
                    if let Some(nx) = ahead(1) {
                        err[y * w + nx] += e * 7.0 / 16.0;
                    }
                    if y + 1 < h {
                        if let Some(nx) = ahead(-1) {
                            err[(y + 1) * w + nx] += e * 3.0 / 16.0;
                        }
                        err[(y + 1) * w + x] += e * 5.0 / 16.0;
                        if let Some(nx) = ahead(1) {
                            err[(y + 1) * w + nx] += e * 1.0 / 16.0;
                        }
                    }
                }
            }
            out
        }
    }
}

/// Encode a tone image as PNG: 8-bit grey (with alpha for a transparent background) or 1 bit,
/// the resolution in pHYs (pixels per metre), the given text chunks.
pub fn encode_png(image: &ToneImage, opts: &PngOptions) -> Result<Vec<u8>, OutputError> {
    if !(opts.dpi > 0.0 && opts.dpi.is_finite()) {
        return Err(OutputError::BadDpi(opts.dpi));
    }
    if opts.bilevel != Bilevel::Off && opts.background == Background::Transparent {
        return Err(OutputError::BilevelTransparent);
    }
    let (w, h) = (image.width, image.height);
    let grey = grey_bytes(image);
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        let ppm = pixels_per_metre(opts.dpi);
        enc.set_pixel_dims(Some(png::PixelDimensions {
            xppu: ppm,
            yppu: ppm,
            unit: png::Unit::Meter,
        }));
        enc.set_compression(png::Compression::Balanced);
        for (k, t) in &opts.text {
            enc.add_text_chunk(k.clone(), t.clone())?;
        }
        let data: Vec<u8> = if opts.bilevel != Bilevel::Off {
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::One);
            let bits = bilevel_bits(&grey, w, h, opts.bilevel);
            let row_bytes = (w as usize).div_ceil(8);
            let mut packed = vec![0u8; row_bytes * h as usize];
            for y in 0..h as usize {
                for x in 0..w as usize {
                    if bits[y * w as usize + x] {
                        packed[y * row_bytes + x / 8] |= 0x80 >> (x % 8);
                    }
                }
            }
            packed
        } else if opts.background == Background::Transparent {
            enc.set_color(png::ColorType::GrayscaleAlpha);
            enc.set_depth(png::BitDepth::Eight);
            let mut la = Vec::with_capacity(grey.len() * 2);
            for (g, t) in grey.iter().zip(&image.tone) {
                la.push(*g);
                la.push(if t.is_nan() { 0 } else { 255 });
            }
            la
        } else {
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            grey
        };
        let mut writer = enc.write_header()?;
        writer.write_image_data(&data)?;
        writer.finish()?;
    }
    Ok(out)
}

/// Standard base64 (RFC 4648, with padding).
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= chunk.len() {
                s.push(ALPHABET[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// Escape text for XML content and attribute values.
pub fn xml_escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            '\'' => o.push_str("&apos;"),
            c => o.push(c),
        }
    }
    o
}

/// An SVG document of `width × height` px drawn at `px_per_mm`, so it prints true to scale:
/// its `width`/`height` are in mm and its user units are pixels. The PNG is embedded as a
/// data URI covering the whole drawing; `title` is escaped.
pub fn svg_with_png(png: &[u8], width: u32, height: u32, px_per_mm: f64, title: &str) -> String {
    format!(
        concat!(
            "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n",
            "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"{wmm:.4}mm\" height=\"{hmm:.4}mm\" viewBox=\"0 0 {w} {h}\">\n",
            "<title>{title}</title>\n",
            "<image x=\"0\" y=\"0\" width=\"{w}\" height=\"{h}\" image-rendering=\"optimizeQuality\" href=\"data:image/png;base64,{data}\"/>\n",
            "</svg>\n"
        ),
        wmm = width as f64 / px_per_mm,
        hmm = height as f64 / px_per_mm,
        w = width,
        h = height,
        title = xml_escape(title),
        data = base64(png),
    )
}

/// Write `bytes` to `path` atomically: to a temporary file in the same folder, flushed and
/// synced, then renamed over `path`. A crash leaves either the old file or the new one.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let io = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&dir).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "figure".into());
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp(w: u32, h: u32) -> ToneImage {
        let mut img = ToneImage::empty(w, h);
        for y in 0..h {
            for x in 1..w {
                img.tone[(y * w + x) as usize] = x as f32 / (w - 1) as f32;
            }
        }
        img
    }

    #[test]
    fn png_records_the_resolution_and_reads_back() {
        let img = ramp(37, 5);
        let opts = PngOptions {
            dpi: 600.0,
            background: Background::Transparent,
            bilevel: Bilevel::Off,
            text: vec![("Software".into(), "sherd".into())],
        };
        let bytes = encode_png(&img, &opts).unwrap();
        assert_eq!(bytes, encode_png(&img, &opts).unwrap());
        let dec = png::Decoder::new(std::io::Cursor::new(&bytes));
        let reader = dec.read_info().unwrap();
        let info = reader.info();
        let dims = info.pixel_dims.unwrap();
        assert_eq!(dims.xppu, 23622);
        assert_eq!(dims.unit, png::Unit::Meter);
        assert_eq!(info.color_type, png::ColorType::GrayscaleAlpha);
        let decoded = image::load_from_memory(&bytes).unwrap().to_luma_alpha8();
        assert_eq!(decoded.get_pixel(0, 0).0, [255, 0]);
        assert_eq!(decoded.get_pixel(36, 0).0, [255, 255]);
        assert_eq!(decoded.get_pixel(18, 0).0[0], 128);
    }

    #[test]
    fn bilevel_is_one_bit_and_keeps_the_mean_tone() {
        let img = ramp(64, 64);
        let opts = PngOptions {
            dpi: 300.0,
            background: Background::White,
            bilevel: Bilevel::Dither,
            text: vec![],
        };
        let bytes = encode_png(&img, &opts).unwrap();
        let dec = png::Decoder::new(std::io::Cursor::new(&bytes));
        let reader = dec.read_info().unwrap();
        assert_eq!(reader.info().bit_depth, png::BitDepth::One);
        let g = image::load_from_memory(&bytes).unwrap().to_luma8();
        let mean = g.pixels().map(|p| p.0[0] as f64).sum::<f64>() / (64.0 * 64.0) / 255.0;
        let target = grey_bytes(&img).iter().map(|&v| v as f64).sum::<f64>() / 4096.0 / 255.0;
        assert!((mean - target).abs() < 0.02, "{mean} vs {target}");
        let transparent = PngOptions {
            background: Background::Transparent,
            ..opts
        };
        assert!(matches!(
            encode_png(&img, &transparent),
            Err(OutputError::BilevelTransparent)
        ));
    }

    #[test]
    fn base64_and_svg() {
        assert_eq!(base64(b""), "");
        assert_eq!(base64(b"f"), "Zg==");
        assert_eq!(base64(b"fo"), "Zm8=");
        assert_eq!(base64(b"foobar"), "Zm9vYmFy");
        let svg = svg_with_png(b"x", 2362, 100, 600.0 / 25.4, "a <b>");
        assert!(svg.contains("width=\"99.9913mm\""), "{svg}");
        assert!(svg.contains("a &lt;b&gt;"));
    }

    #[test]
    fn atomic_write_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("sub/f.png");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        assert_eq!(std::fs::read_dir(p.parent().unwrap()).unwrap().count(), 1);
    }
}
