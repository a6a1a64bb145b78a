//! A simple RGB frame of an environment for `render_mode="rgb_array"`: a top view (x
//! right, y up) beside a side view (x right, z up), every collider drawn as the wire
//! frame of its oriented bounding box (the ground left out), the rope as a polyline and
//! the target as a cross.

use crane_core::DVec3;
use crane_sim::Env;
use rapier3d::prelude::*;

/// Height of a frame (px); a frame is two square views side by side.
pub const FRAME_PX: usize = 320;

type Rgb = [u8; 3];
const BACKGROUND: Rgb = [250, 250, 247];
const SCENE: Rgb = [120, 120, 120];
const CRANE: Rgb = [230, 140, 20];
const LOAD: Rgb = [140, 80, 30];
const ROPE: Rgb = [30, 60, 200];
const TARGET: Rgb = [210, 30, 30];
const AXIS: Rgb = [200, 200, 200];

/// Colliders larger than this in some horizontal direction (m) are the ground: not drawn.
const GROUND_EXTENT_M: f32 = 40.0;

/// The world box a frame shows, fixed per environment so that a video does not jump.
#[derive(Debug, Clone, Copy)]
pub struct View {
    min: DVec3,
    max: DVec3,
}

impl View {
    /// The box around everything drawn in `env`'s current world, padded by 1 m, with
    /// room for the crane's reach above the tip.
    pub fn of(env: &Env) -> View {
        let w = env.world();
        let mut min = DVec3::splat(f64::INFINITY);
        let mut max = DVec3::splat(f64::NEG_INFINITY);
        for (_, c) in w.world.colliders.iter() {
            let a = c.compute_aabb();
            let (lo, hi) = (a.mins.as_dvec3(), a.maxs.as_dvec3());
            if is_ground(lo, hi) {
                continue;
            }
            min = min.min(lo);
            max = max.max(hi);
        }
        let t = env.task().target;
        min = min.min(t);
        max = max.max(t);
        let pad = DVec3::splat(1.0);
        let mut min = min - pad;
        let max = max + pad;
        min.z = min.z.min(0.0);
        View { min, max }
    }

    /// Pixel of world point `p` in a square panel of `FRAME_PX`, projected on axes
    /// `(h, v)` (0 = x, 1 = y, 2 = z), with one scale for both axes.
    fn pixel(&self, p: DVec3, (h, v): (usize, usize)) -> (f64, f64) {
        let span = (self.max - self.min).max_element().max(1e-6);
        let px = FRAME_PX as f64 - 1.0;
        let x = (p[h] - self.min[h]) / span * px;
        let y = px - (p[v] - self.min[v]) / span * px;
        (x, y)
    }
}

fn is_ground(lo: DVec3, hi: DVec3) -> bool {
    let e = hi - lo;
    e.x as f32 > GROUND_EXTENT_M || e.y as f32 > GROUND_EXTENT_M
}

/// An RGB image, rows top down.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        let mut px = Vec::with_capacity(w * h * 3);
        for _ in 0..w * h {
            px.extend_from_slice(&BACKGROUND);
        }
        Canvas { w, h, px }
    }

    fn dot(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    /// A line `width` px wide from `a` to `b`, clipped to the canvas.
    fn line(&mut self, a: (f64, f64), b: (f64, f64), c: Rgb, width: i64) {
        let steps = (b.0 - a.0)
            .abs()
            .max((b.1 - a.1).abs())
            .ceil()
            .clamp(1.0, 4096.0) as i64;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let x = (a.0 + (b.0 - a.0) * t).round() as i64;
            let y = (a.1 + (b.1 - a.1) * t).round() as i64;
            for dx in 0..width {
                for dy in 0..width {
                    self.dot(x + dx - width / 2, y + dy - width / 2, c);
                }
            }
        }
    }
}

/// The 12 edges of a collider's oriented bounding box, in world coordinates.
fn box_edges(c: &Collider) -> Vec<(DVec3, DVec3)> {
    let a = c.shape().compute_local_aabb();
    let pose = c.position();
    let corner = |i: usize| {
        let v = Vector::new(
            if i & 1 == 0 { a.mins.x } else { a.maxs.x },
            if i & 2 == 0 { a.mins.y } else { a.maxs.y },
            if i & 4 == 0 { a.mins.z } else { a.maxs.z },
        );
        pose.transform_point(v).as_dvec3()
    };
    let mut out = Vec::with_capacity(12);
    for i in 0..8 {
        for bit in [1, 2, 4] {
            if i & bit == 0 {
                out.push((corner(i), corner(i | bit)));
            }
        }
    }
    out
}

/// The frame of `env` now: `FRAME_PX` rows of `2 * FRAME_PX` RGB pixels.
pub fn frame(env: &Env, view: &View) -> Vec<u8> {
    let mut cv = Canvas::new(2 * FRAME_PX, FRAME_PX);
    let w = env.world();
    let panels = [((0usize, 1usize), 0usize), ((0, 2), FRAME_PX)];
    for (axes, x0) in panels {
        let at = |p: DVec3| {
            let (x, y) = view.pixel(p, axes);
            (x + x0 as f64, y)
        };
        // Panel border and the ground line of the side view.
        let (lo, hi) = (0.0 + x0 as f64, (x0 + FRAME_PX - 1) as f64);
        let top = 0.0;
        let bottom = (FRAME_PX - 1) as f64;
        for (a, b) in [
            ((lo, top), (hi, top)),
            ((hi, top), (hi, bottom)),
            ((hi, bottom), (lo, bottom)),
            ((lo, bottom), (lo, top)),
        ] {
            cv.line(a, b, AXIS, 1);
        }
        if axes.1 == 2 {
            let g0 = at(DVec3::new(view.min.x, 0.0, 0.0));
            let g1 = at(DVec3::new(view.max.x, 0.0, 0.0));
            cv.line(g0, g1, AXIS, 1);
        }
        for (h, c) in w.world.colliders.iter() {
            let aabb = c.compute_aabb();
            if is_ground(aabb.mins.as_dvec3(), aabb.maxs.as_dvec3()) {
                continue;
            }
            let colour = if w.crane_colliders.iter().any(|(k, _)| *k == h) {
                CRANE
            } else if w.load_colliders.iter().any(|(k, _)| *k == h) {
                LOAD
            } else {
                SCENE
            };
            for (a, b) in box_edges(c) {
                cv.line(at(a), at(b), colour, 1);
            }
        }
        let mut rope = vec![w.tip()];
        rope.extend(w.rope.iter().map(|r| w.pos(*r)));
        rope.push(w.pos(w.hook));
        for pair in rope.windows(2) {
            cv.line(at(pair[0]), at(pair[1]), ROPE, 2);
        }
        let t = at(env.task().target);
        cv.line((t.0 - 5.0, t.1 - 5.0), (t.0 + 5.0, t.1 + 5.0), TARGET, 2);
        cv.line((t.0 - 5.0, t.1 + 5.0), (t.0 + 5.0, t.1 - 5.0), TARGET, 2);
    }
    cv.px
}
