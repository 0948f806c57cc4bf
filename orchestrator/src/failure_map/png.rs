//! The failure map's PNG files: 8-bit RGB, deflated, through the `png` crate.

use std::path::Path;

/// Encode `rgb` (8-bit RGB rows, top first) of `w` x `h` pixels as a PNG.
pub fn png_bytes(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>, png::EncodingError> {
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    encoder.set_compression(png::Compression::Balanced);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    Ok(out)
}

pub fn write_png(path: &Path, rgb: &[u8], size: (u32, u32)) -> Result<(), String> {
    let bytes = png_bytes(rgb, size).map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 64 x 48 image decodes back to its pixels, and the deflated file is smaller than the
    /// pixels themselves (a map of flat colours compresses many times over).
    #[test]
    fn a_png_decodes_to_its_pixels_and_is_deflated() {
        let (w, h) = (64u32, 48u32);
        let rgb: Vec<u8> = (0..w * h)
            .flat_map(|k| {
                let (x, y) = (k % w, k / w);
                if x < y {
                    [200, 30, 30]
                } else {
                    [20, 20, (x * 4) as u8]
                }
            })
            .collect();
        let bytes = png_bytes(&rgb, (w, h)).unwrap();
        assert!(bytes.len() < rgb.len() / 4, "{} bytes", bytes.len());
        let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
            .read_info()
            .unwrap();
        let mut pixels = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!((info.width, info.height), (w, h));
        assert_eq!(info.color_type, png::ColorType::Rgb);
        assert_eq!(&pixels[..info.buffer_size()], rgb.as_slice());
    }
}
