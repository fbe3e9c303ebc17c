//! Pinhole camera geometry: image positions to normalised image coordinates.

/// `K⁻¹p` at image position `(u, v)`, x and y (its z is 1).
pub fn normalised(k: &[[f64; 3]; 3], u: f64, v: f64) -> [f64; 2] {
    // K is upper triangular: [fx s cx; 0 fy cy; 0 0 1].
    let (fx, s, cx, fy, cy) = (k[0][0], k[0][1], k[0][2], k[1][1], k[1][2]);
    let y = (v - cy) / fy;
    [(u - cx - s * y) / fx, y]
}
