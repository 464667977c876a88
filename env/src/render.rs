//! Rendering of the task to RGB pixels with tiny-skia (a maintained 2-D rasterizer). Reads the
//! state only; the simulation never depends on it.

use crate::error::{PmetError, Result};
use crate::geometry::{v2, Pose, V2};
use crate::task::PushTask;
use tiny_skia::{Color, FillRule, Paint, PathBuilder, Pixmap, Stroke, StrokeDash, Transform};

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

fn draw(task: &PushTask, width: u32, height: u32) -> Pixmap {
    let mut pm = Pixmap::new(width.max(16), height.max(16)).expect("non-zero size");
    pm.fill(Color::from_rgba8(250, 250, 247, 255));
    let t = &task.scenario().table;
    let (lo, hi) = (
        v2(t.workspace_min[0], t.workspace_min[1]),
        v2(t.workspace_max[0], t.workspace_max[1]),
    );
    let (w, h) = (pm.width() as f64, pm.height() as f64);
    let margin = 0.04 * w.min(h);
    let scale = ((w - 2.0 * margin) / (hi.x - lo.x)).min((h - 2.0 * margin) / (hi.y - lo.y));
    // table frame → pixels (y up on the table is up in the image)
    let px = |p: V2| {
        (
            (margin + (p.x - lo.x) * scale) as f32,
            (h - margin - (p.y - lo.y) * scale) as f32,
        )
    };
    let poly = |pts: &[V2]| {
        let mut pb = PathBuilder::new();
        for (i, p) in pts.iter().enumerate() {
            let (x, y) = px(*p);
            if i == 0 {
                pb.move_to(x, y)
            } else {
                pb.line_to(x, y)
            }
        }
        pb.close();
        pb.finish()
    };
    let id = Transform::identity();
    if let Some(path) = poly(&[lo, v2(hi.x, lo.y), hi, v2(lo.x, hi.y)]) {
        pm.fill_path(
            &path,
            &paint(236, 234, 226, 255),
            FillRule::Winding,
            id,
            None,
        );
        pm.stroke_path(
            &path,
            &paint(160, 160, 150, 255),
            &Stroke {
                width: 1.0,
                ..Stroke::default()
            },
            id,
            None,
        );
    }
    let Some(sim) = task.sim() else {
        return pm;
    };
    let stroke = |width: f32| Stroke {
        width,
        ..Stroke::default()
    };
    if let Some(path) = poly(&sim.outline_world().pts) {
        pm.fill_path(
            &path,
            &paint(196, 150, 100, 255),
            FillRule::Winding,
            id,
            None,
        );
        pm.stroke_path(&path, &paint(120, 85, 50, 255), &stroke(1.0), id, None);
    }
    if let Some(m) = task.model() {
        let ctrl: Vec<V2> = m.control_points.iter().map(|p| v2(p[0], p[1])).collect();
        let place = |pose: &Pose| ctrl.iter().map(|p| pose.apply(*p)).collect::<Vec<_>>();
        if let Some(path) = poly(&place(&task.goal())) {
            let mut s = stroke(2.0);
            s.dash = StrokeDash::new(vec![6.0, 4.0], 0.0);
            pm.stroke_path(&path, &paint(30, 150, 60, 255), &s, id, None);
        }
        if let Some(path) = poly(&place(&task.estimate())) {
            pm.stroke_path(&path, &paint(40, 80, 200, 255), &stroke(1.5), id, None);
        }
    }
    let dot = (0.6 * scale / 1000.0).clamp(0.8, 3.0) as f32;
    for c in task.last_cloud() {
        let (x, y) = px(v2(c[0], c[1]));
        if let Some(path) = PathBuilder::from_circle(x, y, dot) {
            pm.fill_path(&path, &paint(210, 40, 40, 200), FillRule::Winding, id, None);
        }
    }
    if let Some((a, b)) = task.last_push() {
        let mut pb = PathBuilder::new();
        let (ax, ay) = px(a);
        let (bx, by) = px(b);
        pb.move_to(ax, ay);
        pb.line_to(bx, by);
        if let Some(path) = pb.finish() {
            pm.stroke_path(&path, &paint(20, 20, 20, 255), &stroke(2.0), id, None);
        }
    }
    let tip = sim.finger_position();
    let (x, y) = px(tip);
    if let Some(path) = PathBuilder::from_circle(x, y, (sim.world().tip_radius() * scale) as f32) {
        pm.fill_path(&path, &paint(90, 90, 95, 255), FillRule::Winding, id, None);
    }
    pm
}

fn rgb(pm: &Pixmap) -> Vec<u8> {
    // opaque background, so the premultiplied RGBA is plain RGBA
    pm.data()
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect()
}
