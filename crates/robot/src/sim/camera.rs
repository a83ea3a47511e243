//! The simulated robot's camera: a small scene seen from the robot's pose (coloured posts on a
//! circle around the origin, so that turning and driving visibly change the view), with the
//! capture time and the pose printed on it, encoded as JPEG.

use super::motion::SimState;
use font8x8::UnicodeFonts;

/// Posts stand on a circle of this radius (m) around the origin, evenly spaced.
const POST_CIRCLE_M: f64 = 4.0;
const POSTS: usize = 12;
/// Horizontal field of view, radians (60°).
const FOV: f64 = std::f64::consts::FRAC_PI_3;

/// An RGB image being drawn.
struct Canvas {
    w: usize,
    h: usize,
    rgb: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Self {
        Self {
            w,
            h,
            rgb: vec![0; w * h * 3],
        }
    }

    fn put(&mut self, x: usize, y: usize, c: [u8; 3]) {
        if x < self.w && y < self.h {
            let i = (y * self.w + x) * 3;
            self.rgb[i..i + 3].copy_from_slice(&c);
        }
    }

    fn rect(&mut self, x0: usize, y0: usize, x1: usize, y1: usize, c: [u8; 3]) {
        for y in y0..y1.min(self.h) {
            for x in x0..x1.min(self.w) {
                self.put(x, y, c);
            }
        }
    }

    /// Text in the 8×8 bitmap font, scaled, on a dark band so it reads on any background.
    fn text(&mut self, x0: usize, y0: usize, scale: usize, s: &str) {
        let width = s.chars().count() * 8 * scale;
        self.rect(x0, y0, x0 + width + 2, y0 + 8 * scale + 2, [0, 0, 0]);
        for (i, ch) in s.chars().enumerate() {
            let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
                continue;
            };
            for (row, bits) in glyph.iter().enumerate() {
                for col in 0..8 {
                    if bits & (1 << col) != 0 {
                        let x = x0 + 1 + (i * 8 + col) * scale;
                        let y = y0 + 1 + row * scale;
                        self.rect(x, y, x + scale, y + scale, [255, 255, 255]);
                    }
                }
            }
        }
    }
}

/// `HH:MM:SS.mmm` (UTC) of a time in ms since the epoch.
pub fn clock_text(ms: i64) -> String {
    let day_ms = ms.rem_euclid(86_400_000);
    let (h, m, s, milli) = (
        day_ms / 3_600_000,
        day_ms / 60_000 % 60,
        day_ms / 1000 % 60,
        day_ms % 1000,
    );
    format!("{h:02}:{m:02}:{s:02}.{milli:03}")
}

/// One camera frame as JPEG: the view from `pose` at `now_ms`, frame number `seq`.
pub fn render(
    width: u16,
    height: u16,
    quality: u8,
    pose: &SimState,
    now_ms: i64,
    seq: u64,
) -> Result<Vec<u8>, jpeg_encoder::EncodingError> {
    let (w, h) = (usize::from(width), usize::from(height));
    let mut c = Canvas::new(w, h);
    let horizon = h / 2;
    for y in 0..h {
        let shade = if y < horizon {
            [90, 140, (200 + y * 40 / h.max(1)) as u8]
        } else {
            let g = (110 + (y - horizon) * 60 / h.max(1)) as u8;
            [g, g, g.saturating_sub(20)]
        };
        c.rect(0, y, w, y + 1, shade);
    }
    // Posts, farthest first so near ones cover them.
    let mut posts: Vec<(f64, f64, usize)> = (0..POSTS)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / POSTS as f64;
            let (px, py) = (POST_CIRCLE_M * a.cos(), POST_CIRCLE_M * a.sin());
            let (dx, dy) = (px - pose.x, py - pose.y);
            let bearing = dy.atan2(dx) - pose.theta;
            let bearing = (bearing + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            (dx.hypot(dy).max(0.2), bearing, k)
        })
        .collect();
    posts.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (dist, bearing, k) in posts {
        if bearing.abs() > FOV / 2.0 {
            continue;
        }
        let cx = (w as f64 / 2.0 - bearing / FOV * w as f64) as i64;
        let half_h = (h as f64 * 0.6 / dist) as i64;
        let half_w = (w as f64 * 0.04 / dist).max(1.0) as i64;
        let colour = [
            (60 + k * 40 % 196) as u8,
            (200 - k * 15 % 150) as u8,
            (80 + k * 70 % 170) as u8,
        ];
        let x0 = (cx - half_w).max(0) as usize;
        let x1 = (cx + half_w).max(0) as usize;
        let y0 = (horizon as i64 - half_h).max(0) as usize;
        let y1 = (horizon as i64 + half_h / 2).max(0) as usize;
        c.rect(x0, y0, x1, y1, colour);
    }
    let scale = if w >= 480 { 2 } else { 1 };
    c.text(4, 4, scale, &format!("{} #{seq}", clock_text(now_ms)));
    let pose_text = format!(
        "x {:+.2} y {:+.2} th {:+.0}",
        pose.x,
        pose.y,
        pose.theta.to_degrees()
    );
    c.text(4, 4 + 10 * scale, scale, &pose_text);
    let mut jpeg = Vec::with_capacity(w * h / 4);
    jpeg_encoder::Encoder::new(&mut jpeg, quality).encode(
        &c.rgb,
        width,
        height,
        jpeg_encoder::ColorType::Rgb,
    )?;
    Ok(jpeg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_reads_utc_time_of_day() {
        // 2026-12-13 08:45:12.345 UTC
        assert_eq!(clock_text(1_797_151_512_345), "08:45:12.345");
        assert_eq!(clock_text(0), "00:00:00.000");
    }

    #[test]
    fn a_frame_is_a_jpeg_and_turning_changes_the_view() {
        let here = SimState::default();
        let a = render(320, 240, 75, &here, 0, 1).unwrap();
        assert_eq!(&a[..2], &[0xFF, 0xD8], "JPEG start of image");
        assert_eq!(&a[a.len() - 2..], &[0xFF, 0xD9], "JPEG end of image");
        let turned = SimState { theta: 0.4, ..here };
        let b = render(320, 240, 75, &turned, 0, 1).unwrap();
        assert_ne!(a, b);
    }
}
