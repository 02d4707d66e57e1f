//! One replay's figure: the belief over time, the tool path seen from above, and the
//! operator's against the executed velocity.

use super::*;

/// One replay's figure: the belief over time, the tool path seen from above, and the
/// operator's against the executed linear velocity over time.
pub(super) fn replay_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    trace: &Trace,
    hypotheses: &[String],
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let titled = root.titled(title, (FONT, 20)).map_err(err)?;
    let areas = titled.split_evenly((1, 3));
    let t: Vec<f64> = trace.samples.iter().map(|s| s.t).collect();
    replay_belief(&areas[0], trace, &t, hypotheses)?;
    tool_path(&areas[1], trace)?;
    velocities(&areas[2], trace, &t)?;
    titled.present().map_err(err)
}

/// A replay's first panel: the belief over the `hypotheses` at the sample times `t`.
fn replay_belief<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    trace: &Trace,
    t: &[f64],
    hypotheses: &[String],
) -> Result<(), String> {
    let belief_trace: Vec<(f64, Vec<f64>)> = t
        .iter()
        .zip(&trace.states)
        .map(|(t, s)| (*t, s.belief.clone()))
        .collect();
    belief(
        area,
        "",
        &[("belief".to_string(), belief_trace)],
        &[hypotheses.to_vec()],
    )
}

/// A replay's second panel: the tool path seen from above, from its start (green) to its end
/// (red), with a 5 % margin.
fn tool_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    trace: &Trace,
) -> Result<(), String> {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in &trace.tool {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let pad = 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(0.02);
    let mut path = ChartBuilder::on(area)
        .caption("tool path (top view)", (FONT, 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(lo[0] - pad..hi[0] + pad, lo[1] - pad..hi[1] + pad)
        .map_err(err)?;
    path.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    path.draw_series(LineSeries::new(
        trace.tool.iter().map(|p| (p[0], p[1])),
        BLUE.stroke_width(2),
    ))
    .map_err(err)?;
    if let (Some(a), Some(b)) = (trace.tool.first(), trace.tool.last()) {
        path.draw_series([
            Circle::new((a[0], a[1]), 4, GREEN.filled()),
            Circle::new((b[0], b[1]), 4, RED.filled()),
        ])
        .map_err(err)?;
    }
    Ok(())
}

/// A replay's third panel: the operator's (dashed) against the executed linear velocity
/// components at the sample times `t`.
fn velocities<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    trace: &Trace,
    t: &[f64],
) -> Result<(), String> {
    let vmax = trace
        .states
        .iter()
        .map(|s| &s.twist[..])
        .chain(trace.executed_twist.iter().map(|w| &w[..]))
        .flat_map(|w| w.iter().take(3).map(|x| x.abs()))
        .fold(0.01, f64::max);
    let t_end = t.last().copied().unwrap_or(1.0).max(1e-3);
    let mut vel = ChartBuilder::on(area)
        .caption("operator (dashed) vs executed velocity", (FONT, 16))
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(45)
        .build_cartesian_2d(0.0..t_end, -1.1 * vmax..1.1 * vmax)
        .map_err(err)?;
    vel.configure_mesh()
        .x_desc("t (s)")
        .y_desc("m/s")
        .label_style((FONT, 11))
        .draw()
        .map_err(err)?;
    for (k, name) in ["vx", "vy", "vz"].iter().enumerate() {
        let colour = Palette99::pick(k).to_rgba();
        vel.draw_series(LineSeries::new(
            t.iter().zip(&trace.executed_twist).map(|(t, w)| (*t, w[k])),
            colour.stroke_width(2),
        ))
        .map_err(err)?
        .label(*name)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour.stroke_width(2)));
        vel.draw_series(DashedLineSeries::new(
            t.iter().zip(&trace.states).map(|(t, s)| (*t, s.twist[k])),
            4,
            3,
            colour.stroke_width(1),
        ))
        .map_err(err)?;
    }
    vel.configure_series_labels()
        .label_font((FONT, 11))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)
}

/// Writes the figure of one replay as `<stem>.svg` and `<stem>.png`; returns the files.
pub fn write_replay(
    trace: &Trace,
    title: &str,
    hypotheses: &[String],
    stem: &Path,
) -> Result<Vec<PathBuf>, super::FigureError> {
    register_font();
    let figure = Figure::Replay {
        title,
        trace,
        hypotheses,
    };
    let written = figure.write(
        with_suffix(stem, ".svg"),
        with_suffix(stem, ".png"),
        (1500, 420),
    )?;
    Ok(written.into())
}
