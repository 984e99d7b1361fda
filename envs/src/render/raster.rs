//! Scan conversion of one screen-space triangle into pixel fragments.

/// A triangle corner in pixel coordinates, with a depth key (larger is nearer) that varies
/// linearly across the screen (for a perspective camera: 1 / depth).
#[derive(Clone, Copy, Debug)]
pub(crate) struct ScreenVertex {
    /// Pixel x (right).
    pub(crate) x: f32,
    /// Pixel y (down).
    pub(crate) y: f32,
    /// Depth key, linear in screen space.
    pub(crate) key: f32,
}

/// Calls `fragment(pixel_index, key, barycentrics)` for every pixel of a `width x height`
/// grid whose centre lies inside the triangle `v` (either winding; edges count as inside).
/// Degenerate or non-finite triangles draw nothing.
pub(crate) fn fill_triangle(
    v: [ScreenVertex; 3],
    width: usize,
    height: usize,
    mut fragment: impl FnMut(usize, f32, [f32; 3]),
) {
    if v.iter()
        .any(|p| !(p.x.is_finite() && p.y.is_finite() && p.key.is_finite()))
    {
        return;
    }
    let area = (v[1].x - v[0].x) * (v[2].y - v[0].y) - (v[1].y - v[0].y) * (v[2].x - v[0].x);
    if area.abs() < 1e-9 {
        return;
    }
    // Pixels whose centre (px + 0.5) lies within the bounding box, clipped to the grid.
    let min_x = v[0].x.min(v[1].x).min(v[2].x);
    let max_x = v[0].x.max(v[1].x).max(v[2].x);
    let min_y = v[0].y.min(v[1].y).min(v[2].y);
    let max_y = v[0].y.max(v[1].y).max(v[2].y);
    let x0 = (min_x - 0.5).ceil().max(0.0);
    let x1 = (max_x - 0.5).floor().min(width as f32 - 1.0);
    let y0 = (min_y - 0.5).ceil().max(0.0);
    let y1 = (max_y - 0.5).floor().min(height as f32 - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let (x0, x1, y0, y1) = (x0 as usize, x1 as usize, y0 as usize, y1 as usize);

    // Edge function of the edge opposite corner i, normalised so it is corner i's barycentric
    // weight: e_i(x, y) = a_i x + b_i y + c_i.
    let inv_area = 1.0 / area;
    let edge = |i: usize| {
        let (p, q) = (v[(i + 1) % 3], v[(i + 2) % 3]);
        let a = -(q.y - p.y) * inv_area;
        let b = (q.x - p.x) * inv_area;
        let c = -(a * p.x + b * p.y);
        (a, b, c)
    };
    let edges = [edge(0), edge(1), edge(2)];
    let (fx0, fy0) = (x0 as f32 + 0.5, y0 as f32 + 0.5);
    // Tolerate rounding on shared edges so no pixel falls between two triangles.
    const EPS: f32 = -1e-6;
    for py in y0..=y1 {
        let y = fy0 + (py - y0) as f32;
        let mut w = edges.map(|(a, b, c)| a * fx0 + b * y + c);
        let row = py * width;
        for px in x0..=x1 {
            if w[0] >= EPS && w[1] >= EPS && w[2] >= EPS {
                let key = w[0] * v[0].key + w[1] * v[1].key + w[2] * v[2].key;
                fragment(row + px, key, w);
            }
            for (wi, (a, _, _)) in w.iter_mut().zip(&edges) {
                *wi += a;
            }
        }
    }
}
