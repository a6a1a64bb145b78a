//! The lift paths in 3D (the paper's Figures 6-7): each planner's payload paths on the
//! first targets (a PPO model by its first training seed) over the scene's obstacles,
//! environment and truck, and the crane at the start of episode 0, drawn with plotters'
//! 3D projection as PNG and SVG beside the 2D views.

use crane_core::geometry::{link_collider, pose3};
use crane_core::{DVec3, LinkFrame, Scenario, SceneKind};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::mesh::world_triangles;
use crate::metrics::EpisodeRecord;
use crate::plots::{PlotResult, err};

/// Meshes with more triangles than this (a scanned terrain) are left out of the figure:
/// they would hide the paths and make the SVG large.
pub const MAX_ITEM_TRIANGLES: usize = 3000;

/// A triangle in the world (m) and its fill.
type Face = ([DVec3; 3], RGBColor);

/// The faces of a parry shape placed at `pose`.
fn faces(shape: &dyn parry3d::shape::Shape, pose: &parry3d::math::Pose, c: RGBColor) -> Vec<Face> {
    match world_triangles(shape, pose) {
        Some(t) if t.len() <= MAX_ITEM_TRIANGLES => t.into_iter().map(|t| (t, c)).collect(),
        _ => Vec::new(),
    }
}

/// The scene's faces (ground and large terrain meshes left out) and the crane's at the
/// joints of the start of episode 0's target.
fn scene_faces(s: &Scenario, records: &[EpisodeRecord]) -> Vec<Face> {
    let mut out = Vec::new();
    for it in &s.scene.items {
        let c = match it.kind {
            SceneKind::Ground => continue,
            SceneKind::Obstacle => RGBColor(120, 130, 145),
            SceneKind::Environment => RGBColor(165, 145, 115),
            SceneKind::Truck => RGBColor(70, 95, 140),
        };
        out.extend(faces(it.shape.as_ref(), &it.pose, c));
    }
    let target = records
        .iter()
        .find(|r| r.episode == 0)
        .map_or(s.target.center, |r| r.target);
    let poses = s.crane.poses(&s.start_joints(target));
    for l in s
        .crane
        .shapes
        .iter()
        .filter(|l| l.frame != LinkFrame::Truck)
    {
        let (shape, local) = link_collider(l);
        let pose = pose3(&poses.frame(l.frame)) * local;
        out.extend(faces(shape.as_ref(), &pose, RGBColor(217, 72, 15)));
    }
    out
}

/// Episodes 0 to this minus 1 of each planner are drawn: the same targets for each.
pub const EPISODES_DRAWN: u32 = 10;

/// The planners whose paths are drawn, in the records' order: a PPO model's training
/// seeds are one planner in the tables, and its first seed's entry stands for it here.
fn shown_planners(records: &[EpisodeRecord]) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    let mut groups: Vec<&str> = Vec::new();
    for r in records {
        if out.contains(&r.planner.as_str()) {
            continue;
        }
        match crate::registry::ppo_entry(&r.planner).map(|(m, _)| m.entry) {
            Some(g) if groups.contains(&g) => {}
            Some(g) => {
                groups.push(g);
                out.push(&r.planner);
            }
            None => out.push(&r.planner),
        }
    }
    out
}

/// The figure: a 3D chart, z up, of episodes 0 to [`EPISODES_DRAWN`] - 1 of every
/// planner ([`shown_planners`]).
pub fn paths_3d<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    scenario: &Scenario,
    records: &[EpisodeRecord],
) -> PlotResult {
    let faces = scene_faces(scenario, records);
    let mut lo = DVec3::splat(f64::INFINITY);
    let mut hi = DVec3::splat(f64::NEG_INFINITY);
    let mut grow = |p: DVec3| {
        lo = lo.min(p);
        hi = hi.max(p);
    };
    for (tri, _) in &faces {
        tri.iter().copied().for_each(&mut grow);
    }
    let shown = shown_planners(records);
    let drawn =
        |r: &&EpisodeRecord| r.episode < EPISODES_DRAWN && shown.contains(&r.planner.as_str());
    for r in records.iter().filter(drawn) {
        for t in &r.trace {
            grow(t.payload);
            grow(t.tip);
        }
    }
    let t = &scenario.target;
    let he = DVec3::new(t.half_extents[0], t.half_extents[1], 0.0);
    grow(t.center - he);
    grow(t.center + he);
    lo.z = 0.0;
    // plotters draws the three ranges as a cube: x and y share a scale, z gets one at
    // most twice as large (the caption says by how much), so the lift is not lost in
    // empty sky.
    let mid = (lo + hi) * 0.5;
    let half = (hi - lo).x.max((hi - lo).y) * 0.5 + 0.5;
    let (x0, x1) = (mid.x - half, mid.x + half);
    let (y0, y1) = (mid.y - half, mid.y + half);
    let z1 = (hi.z + 0.5).max(half).min(2.0 * half);
    let stretch = 2.0 * half / z1;
    area.fill(&WHITE).map_err(err)?;
    let caption = if (stretch - 1.0).abs() < 0.05 {
        format!("Lift paths in 3D: {} (m)", scenario.name)
    } else {
        format!(
            "Lift paths in 3D: {} (m; height drawn x{stretch:.1})",
            scenario.name
        )
    };
    // plotters' 3D charts put their second axis up, and their third towards the
    // viewer: (x, z, -y) keeps the world right-handed.
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 22))
        .margin(12)
        .margin_top(56)
        .build_cartesian_3d(x0..x1, 0.0..z1, -y1..-y0)
        .map_err(err)?;
    chart.with_projection(|mut p| {
        p.yaw = 0.55;
        p.pitch = 0.5;
        p.scale = 0.76;
        p.into_matrix()
    });
    let neg = |v: &f64| format!("{:.0}", -v);
    let whole = |v: &f64| format!("{v:.0}");
    chart
        .configure_axes()
        .light_grid_style(BLACK.mix(0.08))
        .max_light_lines(4)
        .label_style(("sans-serif", 13))
        .x_formatter(&whole)
        .y_formatter(&whole)
        .z_formatter(&neg)
        .draw()
        .map_err(err)?;
    let at = |p: DVec3| (p.x, p.z, -p.y);
    // Far faces first, so that near ones cover them.
    let spec = chart.as_coord_spec();
    let depth = |tri: &[DVec3; 3]| {
        let c = (tri[0] + tri[1] + tri[2]) / 3.0;
        spec.projected_depth(&c.x, &c.z, &-c.y)
    };
    let mut order: Vec<(i32, &Face)> = faces.iter().map(|f| (depth(&f.0), f)).collect();
    order.sort_by_key(|(d, _)| *d);
    chart
        .draw_series(order.iter().map(|(_, (tri, c))| {
            Polygon::new(
                tri.iter().map(|p| at(*p)).collect::<Vec<_>>(),
                c.mix(0.55).filled(),
            )
        }))
        .map_err(err)?;
    let corners = [
        t.center + DVec3::new(-he.x, -he.y, 0.0),
        t.center + DVec3::new(he.x, -he.y, 0.0),
        t.center + DVec3::new(he.x, he.y, 0.0),
        t.center + DVec3::new(-he.x, he.y, 0.0),
        t.center + DVec3::new(-he.x, -he.y, 0.0),
    ];
    chart
        .draw_series(std::iter::once(PathElement::new(
            corners.iter().map(|p| at(*p)).collect::<Vec<_>>(),
            RED.stroke_width(2),
        )))
        .map_err(err)?
        .label("target region")
        .legend(|(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], RED.stroke_width(2)));
    for (pi, p) in shown.iter().enumerate() {
        let c = crate::plots::colour(pi);
        // Records pooled under a model's name (Table 3's) hold each episode once per
        // seed: the first, its first seed's, is drawn.
        let mut mine: Vec<&EpisodeRecord> = Vec::new();
        for r in records.iter().filter(drawn).filter(|r| r.planner == *p) {
            if mine.iter().all(|m| m.episode != r.episode) {
                mine.push(r);
            }
        }
        let mut labelled = false;
        for r in &mine {
            // Episode 0, the same target for every planner, bold; the rest faint.
            let style = if r.episode == 0 {
                c.stroke_width(3)
            } else {
                c.mix(0.35).stroke_width(1)
            };
            let s = chart
                .draw_series(LineSeries::new(
                    r.trace.iter().step_by(2).map(|t| at(t.payload)),
                    style,
                ))
                .map_err(err)?;
            if !labelled {
                labelled = true;
                s.label(*p).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], c.stroke_width(3))
                });
            }
        }
    }
    chart
        .draw_series(std::iter::once(Circle::new(
            at(scenario.payload.start),
            5,
            BLACK.filled(),
        )))
        .map_err(err)?
        .label("start")
        .legend(|(x, y)| Circle::new((x + 6, y), 4, BLACK.filled()));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.3))
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)
}
