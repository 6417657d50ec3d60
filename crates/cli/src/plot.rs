//! Line plots as PNG for the benchmark reports, with a built-in 5x7 bitmap font (so that no font
//! file is needed on the machine). Small on purpose: axes, ticks, grid, lines with markers,
//! a legend and labels.

use vge_render::Image;

/// One line of a plot.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Colour, 0..1.
    pub color: [f32; 3],
    /// Points (x, y), drawn in the given order.
    pub points: Vec<(f64, f64)>,
}

/// A plot.
#[derive(Default)]
pub struct Plot {
    /// Title over the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// A base-2 logarithmic x axis (x must be positive), ticked at powers of two.
    pub log_x: bool,
    /// Bars instead of lines: each x a group, one bar per series.
    pub bars: bool,
    /// Named x ticks (position, label) instead of numbers.
    pub x_names: Vec<(f64, String)>,
}

/// 5x7 glyphs, rows top to bottom, bit 4 the leftmost pixel.
fn glyph(c: char) -> [u8; 7] {
    match c.to_ascii_uppercase() {
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1C, 0x12, 0x11, 0x11, 0x11, 0x12, 0x1C],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        '/' => [0x00, 0x01, 0x02, 0x04, 0x08, 0x10, 0x00],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '_' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x1F],
        '|' => [0x04, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        _ => [0x00; 7],
    }
}

struct Canvas {
    img: Image,
}

impl Canvas {
    fn put(&mut self, x: i64, y: i64, c: [f32; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.img.width && (y as usize) < self.img.height {
            self.img.rgb[y as usize * self.img.width + x as usize] = c;
        }
    }

    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [f32; 3], thick: i64) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
            for dx in 0..thick {
                for dy in 0..thick {
                    self.put(x as i64 + dx - thick / 2, y as i64 + dy - thick / 2, c);
                }
            }
        }
    }

    fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, c: [f32; 3]) {
        for yy in y..y + h {
            for xx in x..x + w {
                self.put(xx, yy, c);
            }
        }
    }

    /// Text with its top-left at (x, y), glyphs scaled by `s`; returns the width drawn.
    fn text(&mut self, x: i64, y: i64, s: i64, t: &str, c: [f32; 3]) -> i64 {
        let mut cx = x;
        for ch in t.chars() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.rect(cx + col * s, y + row as i64 * s, s, s, c);
                    }
                }
            }
            cx += 6 * s;
        }
        cx - x
    }

    /// Text rotated a quarter turn (reading bottom to top), its bottom-left at (x, y).
    fn text_up(&mut self, x: i64, y: i64, s: i64, t: &str, c: [f32; 3]) {
        let mut cy = y;
        for ch in t.chars() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        self.rect(x + row as i64 * s, cy - col * s, s, s, c);
                    }
                }
            }
            cy -= 6 * s;
        }
    }
}

fn text_width(t: &str, s: i64) -> i64 {
    t.chars().count() as i64 * 6 * s
}

/// Tick positions: about five round numbers covering lo..hi.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(mag * 10.0);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(t);
        t += step;
    }
    out
}

fn label(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 10.0 {
        format!("{v:.1}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.2}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// The plot area on the image and the data range it shows.
struct Axes {
    left: i64,
    top: i64,
    /// Width of the plot area, pixels.
    pw: i64,
    /// Height of the plot area, pixels.
    ph: i64,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
}

impl Axes {
    /// The pixel of data point (x, y) (x already on the axis's scale).
    fn map(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.left as f64 + (x - self.x0) / (self.x1 - self.x0) * self.pw as f64,
            (self.top + self.ph) as f64 - (y - self.y0) / (self.y1 - self.y0) * self.ph as f64,
        )
    }
}

const BLACK: [f32; 3] = [0.0; 3];
const GREY: [f32; 3] = [0.85; 3];

impl Plot {
    /// Draws the plot on a `w` x `h` white image.
    pub fn draw(&self, w: usize, h: usize) -> Image {
        let mut c = Canvas {
            img: Image::new(w, h, [1.0; 3]),
        };
        let (left, right, top, bottom) = (90i64, 30i64, 50i64, 70i64);
        let (pw, ph) = (w as i64 - left - right, h as i64 - top - bottom);
        let (x0, x1, y0, y1) = self.range();
        let axes = Axes {
            left,
            top,
            pw,
            ph,
            x0,
            x1,
            y0,
            y1,
        };
        self.draw_grid(&mut c, &axes);
        self.draw_series(&mut c, &axes);
        self.draw_legend(&mut c, &axes);
        c.text(left, 14, 2, &self.title, BLACK);
        c.text(
            left + pw / 2 - text_width(&self.x_label, 2) / 2,
            h as i64 - 30,
            2,
            &self.x_label,
            BLACK,
        );
        c.text_up(
            14,
            top + ph / 2 + text_width(&self.y_label, 2) / 2,
            2,
            &self.y_label,
            BLACK,
        );
        c.img
    }

    /// x on the axis's scale (log2 for a logarithmic axis).
    fn fx(&self, x: f64) -> f64 {
        if self.log_x { x.max(1e-300).log2() } else { x }
    }

    /// The data range shown, x0..x1 and y0..y1: the points' range with room around them (bars
    /// half a group either side, lines 5 % right, 8 % above), y from 0 at least.
    fn range(&self) -> (f64, f64, f64, f64) {
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, f64::NEG_INFINITY, 0.0f64, f64::NEG_INFINITY);
        for s in &self.series {
            for &(x, y) in &s.points {
                let x = self.fx(x);
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
        if !x0.is_finite() {
            (x0, x1, y1) = (0.0, 1.0, 1.0);
        }
        if self.bars {
            (x0, x1) = (x0 - 0.6, x1 + 0.6);
        } else {
            if !self.log_x {
                x0 = x0.min(0.0);
            }
            let pad = (x1 - x0).max(1e-9) * 0.05;
            x1 += pad;
            if self.log_x {
                x0 -= pad;
            }
        }
        y1 += (y1 - y0).max(1e-9) * 0.08;
        (x0, x1, y0, y1)
    }

    /// The x ticks: the named ones, powers of two on a log axis, else round numbers.
    fn x_ticks(&self, a: &Axes) -> Vec<(f64, String)> {
        if !self.x_names.is_empty() {
            self.x_names
                .iter()
                .map(|(x, l)| (self.fx(*x), l.clone()))
                .collect()
        } else if self.log_x {
            (a.x0.ceil() as i64..=a.x1.floor() as i64)
                .map(|k| (k as f64, label(2f64.powi(k as i32))))
                .collect()
        } else {
            ticks(a.x0, a.x1)
                .into_iter()
                .map(|t| (t, label(t)))
                .collect()
        }
    }

    /// Grid lines and labels at the ticks, then the two axes.
    fn draw_grid(&self, c: &mut Canvas, a: &Axes) {
        let (left, top, pw, ph) = (a.left, a.top, a.pw, a.ph);
        for (t, l) in self.x_ticks(a) {
            let (px, _) = a.map(t, a.y0);
            c.line((px, top as f64), (px, (top + ph) as f64), GREY, 1);
            c.text(
                px as i64 - text_width(&l, 2) / 2,
                top + ph + 10,
                2,
                &l,
                BLACK,
            );
        }
        for t in ticks(a.y0, a.y1) {
            let (_, py) = a.map(a.x0, t);
            c.line((left as f64, py), ((left + pw) as f64, py), GREY, 1);
            let l = label(t);
            c.text(left - 10 - text_width(&l, 2), py as i64 - 7, 2, &l, BLACK);
        }
        c.line(
            (left as f64, top as f64),
            (left as f64, (top + ph) as f64),
            BLACK,
            2,
        );
        c.line(
            (left as f64, (top + ph) as f64),
            ((left + pw) as f64, (top + ph) as f64),
            BLACK,
            2,
        );
    }

    /// Each series: bars side by side in their group, or a line with square markers.
    fn draw_series(&self, c: &mut Canvas, a: &Axes) {
        let n = self.series.len().max(1) as f64;
        for (si, s) in self.series.iter().enumerate() {
            if self.bars {
                // Groups are one x unit apart; the bars share 80% of it.
                let bw = 0.8 / n;
                for &(x, y) in &s.points {
                    let xl = self.fx(x) - 0.4 + si as f64 * bw;
                    let (ax, ay) = a.map(xl, y);
                    let (bx, by) = a.map(xl + bw, a.y0);
                    c.rect(
                        ax as i64 + 1,
                        ay as i64,
                        (bx - ax) as i64 - 2,
                        (by - ay) as i64,
                        s.color,
                    );
                }
                continue;
            }
            for win in s.points.windows(2) {
                c.line(
                    a.map(self.fx(win[0].0), win[0].1),
                    a.map(self.fx(win[1].0), win[1].1),
                    s.color,
                    2,
                );
            }
            for &(x, y) in &s.points {
                let (px, py) = a.map(self.fx(x), y);
                c.rect(px as i64 - 3, py as i64 - 3, 7, 7, s.color);
            }
        }
    }

    /// The legend, bottom right inside the plot.
    fn draw_legend(&self, c: &mut Canvas, a: &Axes) {
        let lw = self
            .series
            .iter()
            .map(|s| text_width(&s.name, 2))
            .max()
            .unwrap_or(0)
            + 40;
        let lh = self.series.len() as i64 * 22;
        let (lx, mut ly) = (a.left + a.pw - lw - 10, a.top + a.ph - lh - 10);
        c.rect(
            lx - 6,
            ly - 6,
            lw + 12,
            self.series.len() as i64 * 22 + 8,
            [1.0; 3],
        );
        for s in &self.series {
            c.rect(lx, ly + 4, 24, 6, s.color);
            c.text(lx + 32, ly, 2, &s.name, BLACK);
            ly += 22;
        }
    }
}
