//! Animated PNG (APNG) of a frame sequence, written with the `png` crate's animation
//! support, so a run can be watched in any web browser without ParaView. Frames are
//! rendered one at a time by the caller (a long sequence at a large lattice is never
//! held in memory whole) and must all have the size of the first.

use std::path::Path;

use super::atomic::write_atomic;
use super::image::Image;
use super::{OutputError, Result};

/// Write `count` frames, frame k from `frame(k)`, as an APNG at `path` (atomically),
/// each shown `delay_ms` milliseconds, looping forever. The first frame is also the
/// still image viewers without APNG support show.
pub fn write_apng(
    path: &Path,
    count: usize,
    delay_ms: u16,
    mut frame: impl FnMut(usize) -> Result<Image>,
) -> Result<()> {
    if count == 0 {
        return Err(OutputError::invalid(path, "an animation needs a frame"));
    }
    let first = frame(0)?;
    let (w, h) = (first.width, first.height);
    if w == 0 || h == 0 {
        return Err(OutputError::invalid(path, "the image is empty"));
    }
    let png_err = |source| OutputError::Png {
        path: path.to_path_buf(),
        source,
    };
    write_atomic(path, |out| {
        let mut enc = png::Encoder::new(out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_animated(count as u32, 0).map_err(png_err)?;
        enc.set_frame_delay(delay_ms.max(1), 1000)
            .map_err(png_err)?;
        let mut writer = enc.write_header().map_err(png_err)?;
        writer.write_image_data(&first.data).map_err(png_err)?;
        for k in 1..count {
            let img = frame(k)?;
            if (img.width, img.height) != (w, h) {
                return Err(OutputError::invalid(
                    path,
                    format!(
                        "frame {k} is {} x {}, the first {w} x {h}",
                        img.width, img.height
                    ),
                ));
            }
            writer.write_image_data(&img.data).map_err(png_err)?;
        }
        writer.finish().map_err(png_err)
    })
}

/// Width, height and number of frames of an APNG (1 for a still PNG), found by
/// decoding every frame: a check that the file plays.
pub fn decode_apng(path: &Path) -> std::result::Result<(u32, u32, usize), String> {
    let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut reader = png::Decoder::new(file)
        .read_info()
        .map_err(|e| format!("{}: {e}", path.display()))?;
    let declared = reader
        .info()
        .animation_control()
        .map_or(1, |a| a.num_frames as usize);
    let (w, h) = (reader.info().width, reader.info().height);
    let mut buf = vec![0; reader.output_buffer_size()];
    let mut decoded = 0;
    while decoded < declared {
        reader
            .next_frame(&mut buf)
            .map_err(|e| format!("{}: frame {decoded}: {e}", path.display()))?;
        decoded += 1;
    }
    Ok((w, h, decoded))
}

/// Read an 8-bit RGB PNG (as [`Image::save_png`] writes them).
pub fn read_png_rgb(path: &Path) -> Result<Image> {
    let bad = |e: String| OutputError::unreadable(path, e);
    let file = std::fs::File::open(path).map_err(|e| OutputError::io("open", path, e))?;
    let mut reader = png::Decoder::new(file)
        .read_info()
        .map_err(|e| bad(e.to_string()))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| bad(e.to_string()))?;
    if info.color_type != png::ColorType::Rgb || info.bit_depth != png::BitDepth::Eight {
        return Err(bad(format!(
            "{:?} {:?}, not 8-bit RGB",
            info.color_type, info.bit_depth
        )));
    }
    buf.truncate(info.buffer_size());
    Ok(Image {
        width: info.width,
        height: info.height,
        data: buf,
    })
}

/// An APNG of existing PNG frames (all of one size), in the given order.
pub fn write_apng_from_pngs(
    path: &Path,
    frames: &[std::path::PathBuf],
    delay_ms: u16,
) -> Result<()> {
    write_apng(path, frames.len(), delay_ms, |k| read_png_rgb(&frames[k]))
}
