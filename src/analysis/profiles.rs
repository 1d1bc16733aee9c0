//! Depth profiles and SSD metrics (§3.2, Fig. 9–10; MODEL.md "Analysis").
//!
//! Heights h are measured above the lowest attached silica centre, in bins of `bin` R.
//! - Curve 1: attached silica particles per unit volume (bulk ≈ 0.15).
//! - Curve 2: broken joints per unit volume, each at the current midpoint of its two spheres
//!   (joints with a removed sphere left out); *cracks* are broken joints whose two spheres
//!   are both still attached. A broken joint of detached debris not yet removed whose
//!   midpoint lies below the lowest attached centre counts in the first bin (choice: curve 2
//!   keeps every broken joint MODEL.md counts, N_bj of Fig. 8, and h starts at 0).
//! - Roughness part: 0 ≤ h < h_r, where curve 1 is below `bulk_fraction` of the bulk.
//! - SSD thickness: from h_r to the highest crack. Being the extreme of all the cracks, it
//!   grows with the sampled area (docs/accuracy.md §6b).
//! - SSD depth p90: the depth below h_r above which 90 % of the sub-surface cracks lie, a
//!   quantile of their distribution that does not grow with the area.
//! - Mean surface h_s: the height of the flat surface of a body at bulk density that holds as
//!   many attached spheres below the bulk region as the sample does (a Gibbs dividing
//!   surface). h_r is quantised to bins and jumps by whole sphere layers from sample to
//!   sample (docs/accuracy.md §6d); h_s is an integral of the profile and moves smoothly.
//! - Crack depth p90: the depth below h_s above which 90 % of all cracks lie, measured
//!   without the cut at h_r (depths in the roughness part are small or negative).
//! - Decay length: exponential fit ρ_b(h) = A·exp(−h/λ) of the nonzero broken-joint bins
//!   (least squares of ln ρ_b, every nonzero bin weighing alike).
//! - Maximum-likelihood decay length: the same exponential fitted to the broken-joint counts
//!   per bin as Poisson counts, empty bins included ([`exp_ml`]). Each bin weighs by what it
//!   holds, so a tail bin with one broken joint no longer pulls the slope as hard as a bin of
//!   hundreds; between samples it scatters about half as much (docs/accuracy.md §6d).
//! - Sub-surface decay lengths (`ssd_decay_*`): both fits again, over the sub-surface only
//!   (MODEL.md: h ≥ h_r), from the broken joints at h ≥ h_r. The fits above run from h = 0,
//!   through the roughness part, where missing material holds the density down, and through
//!   the first bin's debris; a profile whose roughness part is thin in broken joints can give
//!   them a decay length many times the sub-surface one.

use crate::math::separation;
use crate::model::{joints, Species, Status, System};
use serde::Serialize;

/// The profiles and metrics of one state.
#[derive(Clone, Debug, Serialize)]
pub struct Profiles {
    /// Bin centres.
    pub h: Vec<f64>,
    /// Attached silica particles per unit volume.
    pub particle_density: Vec<f64>,
    /// Broken joints per unit volume.
    pub broken_density: Vec<f64>,
    /// Cracks per unit volume.
    pub crack_density: Vec<f64>,
    /// Bulk particle density (mean of the upper half of the body, top layer excluded).
    pub bulk_density: f64,
    /// Bins in the bulk region that `bulk_density` averages. 0 when the body is consumed down
    /// to its wall layer: the bulk density is then the densest bin's, and h_r, the SSD
    /// metrics and `mean_surface` describe the wall layer, not a body.
    pub bulk_bins: usize,
    /// Roughness thickness h_r.
    pub roughness_thickness: f64,
    /// SSD thickness.
    pub ssd_thickness: f64,
    /// Depth (above h_r) under which 90 % of the sub-surface cracks lie (0 if none).
    pub ssd_depth_p90: f64,
    /// Mean surface h_s (Gibbs dividing surface of the attached silica).
    pub mean_surface: f64,
    /// Depth below h_s above which 90 % of the cracks lie (0 if none).
    pub crack_depth_p90: f64,
    /// Height of the highest crack (−1 if none).
    pub highest_crack: f64,
    /// Number of cracks.
    pub n_cracks: usize,
    /// Decay length λ of the broken-joint density (NaN when the fit is impossible).
    pub decay_length: f64,
    /// R² of the fit of ln ρ_b against h.
    pub decay_fit_r2: f64,
    /// Maximum-likelihood decay length of the broken-joint counts (NaN when there is no
    /// decay to fit; see [`exp_ml`]).
    pub decay_length_ml: f64,
    /// Its standard error from the Fisher information (Poisson counts).
    pub decay_length_ml_se: f64,
    /// Decay length λ of the broken-joint density over the sub-surface, the bins from h_r up
    /// (NaN when the fit is impossible).
    pub ssd_decay_length: f64,
    /// R² of that fit.
    pub ssd_decay_fit_r2: f64,
    /// Maximum-likelihood decay length of the broken-joint counts over the sub-surface.
    pub ssd_decay_length_ml: f64,
    /// Its standard error.
    pub ssd_decay_length_ml_se: f64,
}

/// Computes the profiles of `sys` given the attached flags, in bins of `bin`; the bulk
/// density leaves out the wall layer, `top_layer` thick (`silica.top_layer`).
pub fn profiles(sys: &System, attached: &[bool], bin: f64, bulk_fraction: f64, top_layer: f64) -> Profiles {
    let p = &sys.particles;
    let silica_attached = |i: usize| p.species[i] == Species::Silica as u8 && attached[i] && p.status[i] != Status::Removed as u8;
    let mut h0 = f64::INFINITY;
    let mut h1 = f64::NEG_INFINITY;
    for i in 0..p.len() {
        if silica_attached(i) {
            h0 = h0.min(p.pos[i][2]);
            h1 = h1.max(p.pos[i][2]);
        }
    }
    if !h0.is_finite() {
        h0 = 0.0;
        h1 = 0.0;
    }
    let nbins = (((h1 - h0) / bin).floor() as usize + 1).max(1);
    let vol = sys.lx * sys.ly * bin;
    let bin_of = |h: f64| -> Option<usize> {
        if h < 0.0 {
            return None;
        }
        Some(((h / bin) as usize).min(nbins - 1))
    };
    let mut pd = vec![0.0; nbins];
    // the same spheres as counts per bin, for the mean surface
    let mut spheres = vec![0usize; nbins];
    for i in 0..p.len() {
        if silica_attached(i) {
            if let Some(b) = bin_of(p.pos[i][2] - h0) {
                pd[b] += 1.0 / vol;
                spheres[b] += 1;
            }
        }
    }
    let mut bd = vec![0.0; nbins];
    // the same broken joints as counts, for the maximum-likelihood fit
    let mut counts = vec![0.0; nbins];
    let mut cd = vec![0.0; nbins];
    let mut crack_heights = Vec::new();
    // every counted broken joint's height, unclamped, for the sub-surface fits
    let mut broken_heights = Vec::new();
    let j = &sys.joints;
    for b in 0..j.len() {
        if j.broken[b] == 0 || j.kind[b] != joints::SILICA {
            continue;
        }
        let [i, m] = j.pairs[b];
        let (i, m) = (i as usize, m as usize);
        if p.status[i] == Status::Removed as u8 || p.status[m] == Status::Removed as u8 {
            continue;
        }
        let d = separation(&p.pos[i], &p.pos[m], sys.lx, sys.ly);
        let h = p.pos[i][2] + 0.5 * d.z - h0;
        let crack = attached[i] && attached[m];
        broken_heights.push(h);
        // broken joints below the lowest attached centre count in the first bin
        let k = bin_of(h.max(0.0)).expect("clamped");
        bd[k] += 1.0 / vol;
        counts[k] += 1.0;
        if crack {
            cd[k] += 1.0 / vol;
            crack_heights.push(h);
        }
    }
    let h: Vec<f64> = (0..nbins).map(|k| (k as f64 + 0.5) * bin).collect();
    // bulk: the upper half of the body, without the wall layer (`silica.top_layer`, and at
    // least the top two bins, its surface); the defaults (bins of 1, a layer of 2) exclude
    // the two bins either way. `top` is the highest centre here, while compact measures the
    // layer from the top surface (a radius higher), so this excludes the whole layer and a
    // little of the body below it.
    let top = (h1 - h0).max(0.0);
    let skip = top_layer.max(2.0 * bin);
    let in_bulk: Vec<usize> = (0..nbins).filter(|&k| h[k] >= 0.5 * top && h[k] <= top - skip).collect();
    let bulk = if in_bulk.is_empty() {
        pd.iter().cloned().fold(0.0, f64::max)
    } else {
        in_bulk.iter().map(|&k| pd[k]).sum::<f64>() / in_bulk.len() as f64
    };
    // the mean surface: the spheres of the bins below the bulk region, spread at bulk density
    let bulk_from = in_bulk
        .first()
        .copied()
        .unwrap_or_else(|| (0..nbins).find(|&k| h[k] >= 0.5 * top).unwrap_or(nbins));
    let below: usize = spheres[..bulk_from].iter().sum();
    let h_s = if bulk > 0.0 {
        bulk_from as f64 * bin - below as f64 / (bulk * sys.lx * sys.ly)
    } else {
        0.0
    };
    let first_dense = (0..nbins).find(|&k| pd[k] >= bulk_fraction * bulk).unwrap_or(0);
    let h_r = first_dense as f64 * bin;
    let highest = crack_heights.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ssd = if highest.is_finite() { (highest - h_r).max(0.0) } else { 0.0 };
    let (decay_length, r2) = exp_fit(&h, &bd);
    let (decay_length_ml, decay_length_ml_se) = exp_ml(&h, &counts);
    // the sub-surface: bins from the first dense one, h_r its lower edge, holding the broken
    // joints at h ≥ h_r (none of the first bin's debris below h = 0)
    let mut sub_counts = vec![0.0; nbins - first_dense];
    for &hb in broken_heights.iter().filter(|&&hb| hb >= h_r) {
        let k = bin_of(hb).expect("above h_r ≥ 0").max(first_dense);
        sub_counts[k - first_dense] += 1.0;
    }
    let sub_density: Vec<f64> = sub_counts.iter().map(|n| n / vol).collect();
    let (ssd_decay_length, ssd_decay_fit_r2) = exp_fit(&h[first_dense..], &sub_density);
    let (ssd_decay_length_ml, ssd_decay_length_ml_se) = exp_ml(&h[first_dense..], &sub_counts);
    Profiles {
        h,
        particle_density: pd,
        broken_density: bd,
        crack_density: cd,
        bulk_density: bulk,
        bulk_bins: in_bulk.len(),
        roughness_thickness: h_r,
        ssd_thickness: ssd,
        ssd_depth_p90: depth_quantile(&crack_heights, h_r, 0.9),
        mean_surface: h_s,
        crack_depth_p90: quantile(crack_heights.iter().map(|&h| h - h_s).collect(), 0.9),
        highest_crack: if highest.is_finite() { highest } else { -1.0 },
        n_cracks: crack_heights.len(),
        decay_length,
        decay_fit_r2: r2,
        decay_length_ml,
        decay_length_ml_se,
        ssd_decay_length,
        ssd_decay_fit_r2,
        ssd_decay_length_ml,
        ssd_decay_length_ml_se,
    }
}

/// The `q` quantile of the depths h − h_r of the cracks at h ≥ h_r (0 when there is none).
pub fn depth_quantile(heights: &[f64], h_r: f64, q: f64) -> f64 {
    quantile(heights.iter().filter(|&&h| h >= h_r).map(|&h| h - h_r).collect(), q)
}

/// The `q` quantile of `d`, interpolating linearly between order statistics (0 when empty).
pub fn quantile(mut d: Vec<f64>, q: f64) -> f64 {
    if d.is_empty() {
        return 0.0;
    }
    d.sort_by(f64::total_cmp);
    let x = q * (d.len() - 1) as f64;
    let (k, frac) = (x.floor() as usize, x - x.floor());
    if k + 1 < d.len() {
        d[k] + frac * (d[k + 1] - d[k])
    } else {
        d[k]
    }
}

/// Least-squares fit of ln y = a − x/λ over the points with y > 0; returns (λ, R²), NaN when
/// fewer than three points or no decay.
pub fn exp_fit(x: &[f64], y: &[f64]) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = x.iter().zip(y).filter(|(_, &y)| y > 0.0).map(|(&x, &y)| (x, y.ln())).collect();
    if pts.len() < 3 {
        return (f64::NAN, f64::NAN);
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my) * (p.1 - my)).sum();
    if sxx == 0.0 {
        return (f64::NAN, f64::NAN);
    }
    let slope = sxy / sxx;
    let r2 = if syy == 0.0 { 1.0 } else { sxy * sxy / (sxx * syy) };
    if slope >= 0.0 {
        return (f64::NAN, r2);
    }
    (-1.0 / slope, r2)
}

/// Maximum-likelihood fit of counts n_k ~ Poisson(A·exp(−x_k/λ)) at the points x_k, every
/// point included (an empty bin says as much as a full one); returns (λ, its standard error),
/// NaN when there are fewer than two counts or no decay.
///
/// With A eliminated, the likelihood equation says that the model's mean position equals the
/// counts' mean position: Σ x_k·e^{s·x_k} / Σ e^{s·x_k} = Σ n_k·x_k / Σ n_k, with s = −1/λ.
/// The left side rises with s (its derivative is the model's variance of x), so the root is
/// found by bisection, to the last bit, in a fixed number of steps. The Fisher information
/// for s is N·Var_s(x) (N = Σ n_k), so se(λ) = λ²/√(N·Var_s(x)). That error assumes
/// independent Poisson counts; broken joints come in clusters, so it is a lower bound, and
/// the spread between samples is the error to compare them by.
pub fn exp_ml(x: &[f64], n: &[f64]) -> (f64, f64) {
    assert_eq!(x.len(), n.len(), "exp_ml: {} points and {} counts", x.len(), n.len());
    let none = (f64::NAN, f64::NAN);
    let total: f64 = n.iter().sum();
    if x.len() < 2 || total.is_nan() || total < 2.0 {
        return none;
    }
    let observed = x.iter().zip(n).map(|(x, n)| x * n).sum::<f64>() / total;
    let x0 = x[0];
    // every count at the first point (or a NaN): the likelihood rises without bound towards
    // λ = 0, so there is no decay length to give
    if !observed.is_finite() || observed <= x0 {
        return none;
    }
    // the model's weights at slope s, shifted by x_0 against overflow (s ≤ 0 and x rises)
    let weight = |s: f64, xk: f64| (s * (xk - x0)).exp();
    let mean_at = |s: f64| -> f64 {
        let (mut w, mut m1) = (0.0, 0.0);
        for &xk in x {
            let e = weight(s, xk);
            w += e;
            m1 += e * xk;
        }
        m1 / w
    };
    // no decay: the counts lie no lower than a uniform spread (s = 0) would put them
    if observed >= mean_at(0.0) {
        return none;
    }
    // the steepest slope worth telling apart: a decay length of 1/1000 of the spacing
    let spacing = (x[x.len() - 1] - x0) / (x.len() - 1) as f64;
    let bound = -1000.0 / spacing;
    let (mut lo, mut hi) = (bound, 0.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if mean_at(mid) < observed {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // the root at or beyond the steepest slope: lo never moved
    if lo == bound {
        return none;
    }
    let s = 0.5 * (lo + hi);
    let lambda = -1.0 / s;
    // the model's variance of x at s, about its mean (no cancellation)
    let mean = mean_at(s);
    let (mut w, mut m2) = (0.0, 0.0);
    for &xk in x {
        let e = weight(s, xk);
        w += e;
        m2 += e * (xk - mean) * (xk - mean);
    }
    (lambda, lambda * lambda / (total * m2 / w).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// A simple cubic body of spacing 1 on a 10 × 10 box, 21 layers, with the lowest three
    /// layers thinned to the fractions `kept`, and broken joints between layers 5 and 6.
    fn thinned_lattice(kept: [f64; 3]) -> System {
        let mut sys = System {
            lx: 10.0,
            ly: 10.0,
            ..Default::default()
        };
        for z in 0..21 {
            for n in 0..100 {
                // keep the first kept·100 sites of a thinned layer
                if z < 3 && n as f64 >= kept[z] * 100.0 {
                    continue;
                }
                let (x, y) = ((n % 10) as f64 + 0.5, (n / 10) as f64 + 0.5);
                sys.particles.push([x, y, 100.0 + z as f64], 0.5, Species::Silica, -1);
            }
        }
        let at = |z: usize, n: usize| -> usize {
            (0..z)
                .map(|l| if l < 3 { (kept[l] * 100.0).ceil() as usize } else { 100 })
                .sum::<usize>()
                + n
        };
        for n in 0..4 {
            sys.joints.push(at(5, n), at(6, n), joints::SILICA, [0.0; 3], [0.0; 3], 1.0);
            let last = sys.joints.len() - 1;
            sys.joints.broken[last] = 1;
        }
        sys
    }

    #[test]
    fn mean_surface_is_the_gibbs_surface_and_moves_smoothly() {
        let sys = thinned_lattice([0.25, 0.5, 0.75]);
        let attached = vec![true; sys.particles.len()];
        let pr = profiles(&sys, &attached, 1.0, 0.9, 2.0);
        assert!((pr.bulk_density - 1.0).abs() < 1e-12, "{}", pr.bulk_density);
        // 1.5 layers missing below the bulk: the flat surface of equal content lies at 1.5
        assert!((pr.mean_surface - 1.5).abs() < 1e-12, "{}", pr.mean_surface);
        assert_eq!(pr.roughness_thickness, 3.0);
        // all four cracks at the midpoint 5.5: depth 4 below h_s, 2.5 below h_r
        assert_eq!(pr.n_cracks, 4);
        assert!((pr.crack_depth_p90 - 4.0).abs() < 1e-12, "{}", pr.crack_depth_p90);
        assert!((pr.ssd_depth_p90 - 2.5).abs() < 1e-12, "{}", pr.ssd_depth_p90);
        // the SSD thickness runs from h_r = 3 to the highest crack, 5.5
        assert!((pr.ssd_thickness - 2.5).abs() < 1e-12, "{}", pr.ssd_thickness);
        // a crack whose sphere was detached is no crack, but still a broken joint
        let mut loose = attached.clone();
        loose[sys.joints.pairs[0][1] as usize] = false;
        let pr_loose = profiles(&sys, &loose, 1.0, 0.9, 2.0);
        assert_eq!(pr_loose.n_cracks, 3);
        assert_eq!(pr_loose.broken_density.iter().sum::<f64>(), pr.broken_density.iter().sum::<f64>());
        // the third layer filled to 90 % instead of 75 %: h_r jumps by a whole layer, h_s
        // moves by the 0.15 layer added
        let sys = thinned_lattice([0.25, 0.5, 0.9]);
        let pr = profiles(&sys, &vec![true; sys.particles.len()], 1.0, 0.9, 2.0);
        assert_eq!(pr.roughness_thickness, 2.0);
        assert!((pr.mean_surface - 1.35).abs() < 1e-12, "{}", pr.mean_surface);
        assert!((pr.crack_depth_p90 - 4.15).abs() < 1e-12, "{}", pr.crack_depth_p90);
    }

    #[test]
    fn the_sub_surface_decay_length_leaves_out_the_roughness_part() {
        // h_r = 3 (layers 0–2 thinned); below it, 20 broken joints in bin 0 (debris and the
        // roughness part); above it, 32, 16, 8, 4, 2, 1 in bins 3–8: a decay of ratio 1/2
        // per bin, λ = 1/ln 2, fitted exactly by least squares on the nonzero bins
        let mut sys = thinned_lattice([0.25, 0.5, 0.75]);
        sys.joints = Default::default();
        let layer = |z: usize| -> usize { [0, 25, 75, 150][z.min(3)] + 100 * z.saturating_sub(3) };
        let mut joined = |z: usize, count: usize| {
            for n in 0..count {
                sys.joints
                    .push(layer(z) + n, layer(z + 1) + n, joints::SILICA, [0.0; 3], [0.0; 3], 1.0);
                let last = sys.joints.len() - 1;
                sys.joints.broken[last] = 1;
            }
        };
        joined(0, 20);
        for (k, count) in [32, 16, 8, 4, 2, 1].into_iter().enumerate() {
            joined(3 + k, count);
        }
        let pr = profiles(&sys, &vec![true; sys.particles.len()], 1.0, 0.9, 2.0);
        assert_eq!(pr.roughness_thickness, 3.0);
        assert!((pr.broken_density.iter().sum::<f64>() - 0.83).abs() < 1e-12);
        let lambda = 1.0 / 2f64.ln();
        assert!((pr.ssd_decay_length - lambda).abs() < 1e-12, "{}", pr.ssd_decay_length);
        assert!((pr.ssd_decay_fit_r2 - 1.0).abs() < 1e-12, "{}", pr.ssd_decay_fit_r2);
        // the likelihood fit over bins 3–20, with the empty bins above 8 (the truncated
        // geometric counts lie a little lower than the untruncated model), against exp_ml
        // given those bins by hand
        let x: Vec<f64> = (3..21).map(|k| k as f64 + 0.5).collect();
        let mut n = vec![0.0; 18];
        n[..6].copy_from_slice(&[32.0, 16.0, 8.0, 4.0, 2.0, 1.0]);
        assert_eq!((pr.ssd_decay_length_ml, pr.ssd_decay_length_ml_se), exp_ml(&x, &n));
        assert!((pr.ssd_decay_length_ml / lambda - 1.0).abs() < 0.1, "{}", pr.ssd_decay_length_ml);
        // from h = 0 the pile in bin 0 and the empty bins 1–2 bend both fits away
        assert!((pr.decay_length / lambda - 1.0).abs() > 0.2, "{}", pr.decay_length);
        assert!(pr.decay_fit_r2 < 0.9, "{}", pr.decay_fit_r2);
        assert!(
            (pr.decay_length_ml / pr.ssd_decay_length_ml - 1.0).abs() > 0.2,
            "{}",
            pr.decay_length_ml
        );
        // with no roughness part (h_r = 0), a broken joint of detached debris below the
        // lowest attached centre counts in bin 0 of the profile, but is no part of the
        // sub-surface: 32, 16, …, 1 in bins 0–5 still give λ = 1/ln 2 exactly
        let mut sys = thinned_lattice([1.0; 3]);
        sys.joints = Default::default();
        let mut joined = |z: usize, count: usize| {
            for n in 0..count {
                sys.joints
                    .push(100 * z + n, 100 * (z + 1) + n, joints::SILICA, [0.0; 3], [0.0; 3], 1.0);
                let last = sys.joints.len() - 1;
                sys.joints.broken[last] = 1;
            }
        };
        for (k, count) in [32, 16, 8, 4, 2, 1].into_iter().enumerate() {
            joined(k, count);
        }
        let debris = sys.particles.len();
        sys.particles.push([0.5, 0.5, 98.0], 0.5, Species::Silica, -1);
        sys.particles.push([0.5, 0.5, 97.0], 0.5, Species::Silica, -1);
        sys.joints.push(debris, debris + 1, joints::SILICA, [0.0; 3], [0.0; 3], 1.0);
        let last = sys.joints.len() - 1;
        sys.joints.broken[last] = 1;
        let mut attached = vec![true; sys.particles.len()];
        attached[debris] = false;
        attached[debris + 1] = false;
        let pr = profiles(&sys, &attached, 1.0, 0.9, 2.0);
        assert_eq!(pr.roughness_thickness, 0.0);
        assert!((pr.broken_density[0] - 0.33).abs() < 1e-12, "{}", pr.broken_density[0]);
        assert!((pr.ssd_decay_length - lambda).abs() < 1e-12, "{}", pr.ssd_decay_length);
        assert!((pr.decay_length - lambda).abs() > 1e-3, "{}", pr.decay_length);
    }

    #[test]
    fn the_bulk_leaves_out_the_wall_layer() {
        // the top four layers (17–20) at twice the density, as a wall layer might be
        let mut sys = thinned_lattice([1.0, 1.0, 1.0]);
        for z in 17..21 {
            for n in 0..100 {
                let (x, y) = ((n % 10) as f64 + 0.75, (n / 10) as f64 + 0.5);
                sys.particles.push([x, y, 100.0 + z as f64], 0.5, Species::Silica, -1);
            }
        }
        let all = vec![true; sys.particles.len()];
        // a layer 3 thick leaves out bins 17.5 and up; one 2 thick (two bins) keeps bin 17.5
        let three = profiles(&sys, &all, 1.0, 0.9, 3.0).bulk_density;
        assert!((three - 1.0).abs() < 1e-12, "{three}");
        let two = profiles(&sys, &all, 1.0, 0.9, 2.0).bulk_density;
        assert!((two - 9.0 / 8.0).abs() < 1e-12, "{two}");
        assert_eq!(profiles(&sys, &all, 1.0, 0.9, 3.0).bulk_bins, 7);
        // only the wall layer left attached (the four top layers): no bulk bin, said so
        let layer: Vec<bool> = (0..sys.particles.len()).map(|i| sys.particles.pos[i][2] >= 117.0).collect();
        let consumed = profiles(&sys, &layer, 1.0, 0.9, 3.0);
        assert_eq!(consumed.bulk_bins, 0);
        assert!(consumed.bulk_density > 0.0);
    }

    #[test]
    fn depth_quantile_interpolates_the_sub_surface_cracks() {
        // cracks below h_r = 2 are left out; depths 0, 1, ..., 10 above it
        let h: Vec<f64> = [0.5, 1.0].into_iter().chain((0..=10).map(|k| 2.0 + k as f64)).collect();
        assert_eq!(depth_quantile(&h, 2.0, 0.9), 9.0);
        assert_eq!(depth_quantile(&h, 2.0, 0.95), 9.5);
        assert_eq!(depth_quantile(&h, 2.0, 1.0), 10.0);
        assert_eq!(depth_quantile(&[1.0], 2.0, 0.9), 0.0);
        // a quantile, unlike the deepest crack, does not grow when the sample is repeated
        let twice: Vec<f64> = h.iter().chain(&h).cloned().collect();
        assert!((depth_quantile(&twice, 2.0, 0.9) - 9.0).abs() < 0.5);
    }

    /// The profile log-likelihood of the slope s (A eliminated), for checking the error.
    fn log_likelihood(x: &[f64], n: &[f64], s: f64) -> f64 {
        let total: f64 = n.iter().sum();
        let z: f64 = x.iter().map(|x| (s * x).exp()).sum();
        x.iter().zip(n).map(|(x, n)| n * s * x).sum::<f64>() - total * z.ln()
    }

    #[test]
    fn maximum_likelihood_recovers_decay_and_its_error() {
        // expected counts of an exponential with λ = 2.5: the root is exact, over a long
        // range and over five bins, where the truncation matters
        for bins in [30usize, 5] {
            let x: Vec<f64> = (0..bins).map(|k| k as f64 + 0.5).collect();
            let mu: Vec<f64> = x.iter().map(|x| 400.0 * (-x / 2.5f64).exp()).collect();
            let (l, se) = exp_ml(&x, &mu);
            assert!((l - 2.5).abs() < 1e-9, "{bins} bins: {l}");
            // the error from the curvature of the log-likelihood at the root
            let (s, h) = (-1.0 / l, 1e-4);
            let curv = (log_likelihood(&x, &mu, s + h) - 2.0 * log_likelihood(&x, &mu, s) + log_likelihood(&x, &mu, s - h)) / (h * h);
            let want = l * l / (-curv).sqrt();
            assert!((se / want - 1.0).abs() < 1e-4, "{bins} bins: {se} against {want}");
        }
        // over five bins the error is well above λ/√N: the truncated range tells less
        let x: Vec<f64> = (0..5).map(|k| k as f64 + 0.5).collect();
        let mu: Vec<f64> = x.iter().map(|x| 400.0 * (-x / 2.5f64).exp()).collect();
        let total: f64 = mu.iter().sum();
        assert!(exp_ml(&x, &mu).1 > 1.5 * 2.5 / total.sqrt());
        // Poisson draws: within a few standard errors, and the empty tail bins count
        let x: Vec<f64> = (0..30).map(|k| k as f64 + 0.5).collect();
        let mu: Vec<f64> = x.iter().map(|x| 400.0 * (-x / 2.5f64).exp()).collect();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let draws: Vec<f64> = mu.iter().map(|&m| poisson(&mut rng, m)).collect();
        assert!(draws.iter().filter(|&&c| c == 0.0).count() > 5, "empty bins in the tail");
        let (l, se) = exp_ml(&x, &draws);
        assert!((l - 2.5).abs() < 4.0 * se && se < 0.2, "{l} ± {se}");
        // no decay, too little to fit, everything in the first bin, a NaN count
        assert!(exp_ml(&x, &vec![3.0; 30]).0.is_nan());
        assert!(exp_ml(&x[..1], &[1.0]).0.is_nan());
        let mut first = vec![0.0; 30];
        first[0] = 5.0;
        assert!(exp_ml(&x, &first).0.is_nan() && exp_ml(&x, &first).1.is_nan());
        first[3] = f64::NAN;
        assert!(exp_ml(&x, &first).0.is_nan());
    }

    /// A Poisson draw by inversion (small means only).
    fn poisson(rng: &mut impl rand::Rng, m: f64) -> f64 {
        let (mut k, mut p, mut cdf) = (0.0, (-m).exp(), (-m).exp());
        let u: f64 = rng.gen();
        while u > cdf && k < 10_000.0 {
            k += 1.0;
            p *= m / k;
            cdf += p;
        }
        k
    }

    #[test]
    fn exponential_fit_recovers_decay() {
        let x: Vec<f64> = (0..20).map(|k| k as f64 + 0.5).collect();
        let y: Vec<f64> = x.iter().map(|x| 0.3 * (-x / 4.0f64).exp()).collect();
        let (l, r2) = exp_fit(&x, &y);
        assert!((l - 4.0).abs() < 1e-9 && (r2 - 1.0).abs() < 1e-12);
    }
}
