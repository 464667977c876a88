//! Rendering of the task to RGB pixels with tiny-skia (a maintained 2-D rasterizer). Reads the
//! state only; the simulation never depends on it.

use crate::error::{PmetError, Result};
use crate::geometry::{v2, Pose, V2};
use crate::task::PushTask;
use tiny_skia::{Color, FillRule, Paint, Path, PathBuilder, Pixmap, Stroke, StrokeDash, Transform};

fn paint(r: u8, g: u8, b: u8, a: u8) -> Paint<'static> {
    let mut p = Paint::default();
    p.set_color_rgba8(r, g, b, a);
    p.anti_alias = true;
    p
}

/// Draw the task as a `width`×`height` RGB image (row-major, 3 bytes per pixel): the workspace,
/// the true object (filled), the goal outline (green, dashed), the estimated outline (blue), the
/// last proximity cloud (red dots), the last push line (black) and the fingertip (grey).
pub fn render(task: &PushTask, width: u32, height: u32) -> Vec<u8> {
    rgb(&draw(task, width, height))
}

/// The same image encoded as PNG. A failed encoding is a [`PmetError::Internal`].
pub fn render_png(task: &PushTask, width: u32, height: u32) -> Result<Vec<u8>> {
    draw(task, width, height)
        .encode_png()
        .map_err(|e| PmetError::Internal(format!("PNG encoding: {e}")))
}

/// A pixmap with the table frame mapped onto it: the workspace fills it within a 4 % margin,
/// at one scale on both axes, y up on the table up in the image.
struct Canvas {
    pm: Pixmap,
    lo: V2,
    height: f64,
    margin: f64,
    /// Pixels per metre.
    scale: f64,
}

impl Canvas {
    fn new(width: u32, height: u32, lo: V2, hi: V2) -> Canvas {
        let pm = Pixmap::new(width.max(16), height.max(16)).expect("non-zero size");
        let (w, h) = (pm.width() as f64, pm.height() as f64);
        let margin = 0.04 * w.min(h);
        let scale = ((w - 2.0 * margin) / (hi.x - lo.x)).min((h - 2.0 * margin) / (hi.y - lo.y));
        Canvas {
            pm,
            lo,
            height: h,
            margin,
            scale,
        }
    }

    /// Table frame → pixels.
    fn px(&self, p: V2) -> (f32, f32) {
        (
            (self.margin + (p.x - self.lo.x) * self.scale) as f32,
            (self.height - self.margin - (p.y - self.lo.y) * self.scale) as f32,
        )
    }

    /// The closed polygon through `pts` (table frame), if it has any.
    fn poly(&self, pts: &[V2]) -> Option<Path> {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let (x, y) = self.px(*p);
            if i == 0 {
                pb.move_to(x, y)
            } else {
                pb.line_to(x, y)
            }
        }
        pb.close();
        pb.finish()
    }

    fn fill(&mut self, path: &Path, color: Paint<'static>) {
        self.pm
            .fill_path(path, &color, FillRule::Winding, Transform::identity(), None);
    }

    fn stroke(&mut self, path: &Path, color: Paint<'static>, stroke: &Stroke) {
        self.pm
            .stroke_path(path, &color, stroke, Transform::identity(), None);
    }

    /// A filled disc of `radius` pixels at `p` (table frame).
    fn disc(&mut self, p: V2, radius: f32, color: Paint<'static>) {
        let (x, y) = self.px(p);
        if let Some(path) = PathBuilder::from_circle(x, y, radius) {
            self.fill(&path, color);
        }
    }
}

fn stroke(width: f32) -> Stroke {
    Stroke {
        width,
        ..Stroke::default()
    }
}

fn draw(task: &PushTask, width: u32, height: u32) -> Pixmap {
    let t = &task.scenario().table;
    let (lo, hi) = (
        v2(t.workspace_min[0], t.workspace_min[1]),
        v2(t.workspace_max[0], t.workspace_max[1]),
    );
    let mut cv = Canvas::new(width, height, lo, hi);
    cv.pm.fill(Color::from_rgba8(250, 250, 247, 255));
    if let Some(path) = cv.poly(&[lo, v2(hi.x, lo.y), hi, v2(lo.x, hi.y)]) {
        cv.fill(&path, paint(236, 234, 226, 255));
        cv.stroke(&path, paint(160, 160, 150, 255), &stroke(1.0));
    }
    let Some(sim) = task.sim() else {
        return cv.pm;
    };
    if let Some(path) = cv.poly(&sim.outline_world().pts) {
        cv.fill(&path, paint(196, 150, 100, 255));
        cv.stroke(&path, paint(120, 85, 50, 255), &stroke(1.0));
    }
    if let Some(m) = task.model() {
        let ctrl: Vec<V2> = m.control_points.iter().map(|p| v2(p[0], p[1])).collect();
        let place = |pose: &Pose| ctrl.iter().map(|p| pose.apply(*p)).collect::<Vec<_>>();
        if let Some(path) = cv.poly(&place(&task.goal())) {
            let mut s = stroke(2.0);
            s.dash = StrokeDash::new(vec![6.0, 4.0], 0.0);
            cv.stroke(&path, paint(30, 150, 60, 255), &s);
        }
        if let Some(path) = cv.poly(&place(&task.estimate())) {
            cv.stroke(&path, paint(40, 80, 200, 255), &stroke(1.5));
        }
    }
    let dot = (0.6 * cv.scale / 1000.0).clamp(0.8, 3.0) as f32;
    for c in task.last_cloud() {
        cv.disc(v2(c[0], c[1]), dot, paint(210, 40, 40, 200));
    }
    if let Some((a, b)) = task.last_push() {
        let mut pb = PathBuilder::new();
        let ((ax, ay), (bx, by)) = (cv.px(a), cv.px(b));
        pb.move_to(ax, ay);
        pb.line_to(bx, by);
        if let Some(path) = pb.finish() {
            cv.stroke(&path, paint(20, 20, 20, 255), &stroke(2.0));
        }
    }
    let r = (sim.world().tip_radius() * cv.scale) as f32;
    cv.disc(sim.finger_position(), r, paint(90, 90, 95, 255));
    cv.pm
}

fn rgb(pm: &Pixmap) -> Vec<u8> {
    // opaque background, so the premultiplied RGBA is plain RGBA
    pm.data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}
