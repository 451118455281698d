//! Quintic tail smoothing (paper Appendix C): propagate the terminal correction
//! `Δh = h_opt − h_N` smoothly over the last `K` frames before the key frame `N`.
//!
//! For the 0-based frames `i = N−K+1 … N`: `s_i = (i − (N−K+1))/(K−1)`,
//! `α_i = 10 s_i³ − 15 s_i⁴ + 6 s_i⁵`, `h̃_i = h_i + α_i Δh`, each projected onto the box of
//! the terminal problem (eq. 10). The blend has zero velocity and acceleration at both ends
//! of the window (`α' = α'' = 0` at `s = 0` and `s = 1`), so it joins the untouched frames
//! before the window C².
//!
//! Choices beyond the appendix (documented here on purpose):
//! - **Frames after `N`** (the lift that follows contact) get the full correction, `α = 1`,
//!   so the post-contact motion keeps the hands where the contact put them.
//! - **Yaw**: the yaw component of `Δh` is wrapped to `[−π, π)`, and each corrected yaw is
//!   wrapped back into `[−π, π)` rather than clipped (it is an angle: its box in eq. 10 is its
//!   principal range).
//! - **Short trajectories** (`N < K−1`): the window is the frames available, `0 … N`, with
//!   `K_eff = N + 1` in the formula for `s_i` (so the blend still starts at `α = 0` on frame 0);
//!   `N = 0` gives `α = 1`.
//! - The full `qpos` of a corrected frame is rebuilt from `h̃_i` with that frame's own root
//!   roll/pitch and non-reduced joints; frames before the window are copied unchanged.
//! - As the appendix prescribes, corrected frames are projected onto the box; a raw frame that
//!   already violates the box is therefore clipped too.
//!
//! **Root path** ([`RootPath`]): the appendix adds `α_i Δh` to every coordinate, the root's
//! horizontal position included ([`RootPath::Offset`], the paper). A monocular reconstruction
//! gets the walk's *scale* wrong (the error GVHMR leaves and the emulator reproduces), so the
//! raw walk typically ends its approach well before the key frame at the wrong distance; the
//! offset blend then carries part of the error into the frames where the robot already stands
//! at the object, and a walk that overshoots walks the robot into it. [`RootPath::Similarity`]
//! (genhoi's extension) instead maps the whole horizontal root path through the 2-D similarity
//! about the first frame's position `p₀` that takes the raw key-frame position to the optimised
//! one: `p̃_t = p₀ + S (p_t − p₀)`, `S = k R(θ)` with `S (p_N − p₀) = p̃_N − p₀`. The corrected
//! path is the raw one re-scaled and turned: it starts where the robot stands, keeps the raw
//! timing, never passes the raw path's own end, and is as smooth as the raw path (it is a linear
//! map of it). Height, yaw, waist pitch and arms keep the quintic blend. When the raw path moves
//! less than [`MIN_SIMILARITY_DISPLACEMENT`] the similarity is ill-conditioned and the offset
//! blend is used.

use nalgebra::UnitQuaternion;

use crate::error::{Error, Result};
use crate::kinematics::Kinematics;
use crate::reduced::{wrap_angle, Humanoid, YAW};

/// How the horizontal root position takes the terminal correction (see the module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RootPath {
    /// The paper's quintic offset blend over the window, like every other coordinate.
    #[default]
    Offset,
    /// The whole raw path mapped through the similarity about frame 0 that ends at the optimum.
    Similarity,
}

impl RootPath {
    /// Parses `"offset"` or `"similarity"`.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "offset" => Ok(RootPath::Offset),
            "similarity" => Ok(RootPath::Similarity),
            other => Err(Error::invalid(
                "root_path",
                format!("'offset' or 'similarity', got '{other}'"),
            )),
        }
    }
}

/// Raw horizontal root displacement (m, frame 0 → key frame) below which
/// [`RootPath::Similarity`] falls back to the offset blend.
pub const MIN_SIMILARITY_DISPLACEMENT: f64 = 0.1;

/// A 2-D similarity about `origin`: `p ↦ origin + [[a, −b], [b, a]] (p − origin)`, i.e. a scale
/// `k = |a + ib|` and a turn `θ = arg(a + ib)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RootSimilarity {
    pub origin: [f64; 2],
    pub a: f64,
    pub b: f64,
}

impl RootSimilarity {
    /// The similarity about `origin` that maps `from` to `to`, or `None` when `from` is within
    /// [`MIN_SIMILARITY_DISPLACEMENT`] of `origin`.
    pub fn mapping(origin: [f64; 2], from: [f64; 2], to: [f64; 2]) -> Option<Self> {
        let u = [from[0] - origin[0], from[1] - origin[1]];
        let v = [to[0] - origin[0], to[1] - origin[1]];
        let norm2 = u[0] * u[0] + u[1] * u[1];
        if norm2.sqrt() < MIN_SIMILARITY_DISPLACEMENT {
            return None;
        }
        // (a + ib) u = v in complex numbers.
        Some(RootSimilarity {
            origin,
            a: (v[0] * u[0] + v[1] * u[1]) / norm2,
            b: (v[1] * u[0] - v[0] * u[1]) / norm2,
        })
    }

    /// The image of the point `(x, y)`.
    pub fn apply(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.origin[0], y - self.origin[1]);
        (
            self.origin[0] + self.a * dx - self.b * dy,
            self.origin[1] + self.b * dx + self.a * dy,
        )
    }
}

/// The quintic smoothstep `α(s) = 10s³ − 15s⁴ + 6s⁵`.
pub fn smoothstep(s: f64) -> f64 {
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// Blend weight of frame `frame` for key frame `key_frame` and window `window` (`K`),
/// including the extensions in the module docs.
pub fn blend_weight(frame: usize, key_frame: usize, window: usize) -> f64 {
    if frame >= key_frame {
        return 1.0;
    }
    let start = (key_frame + 1).saturating_sub(window);
    if frame < start {
        return 0.0;
    }
    let span = key_frame - start; // K_eff − 1 ≥ 1 here
    smoothstep((frame - start) as f64 / span as f64)
}

/// Projects a reduced state onto the box: yaw wrapped, every other coordinate clipped.
pub fn project_state(state: &mut [f64], bounds: &[(f64, f64)]) {
    for (k, (value, (lower, upper))) in state.iter_mut().zip(bounds).enumerate() {
        *value = if k == YAW {
            wrap_angle(*value)
        } else {
            value.max(*lower).min(*upper)
        };
    }
}

/// Smooths the tail of `qpos_traj` (`T × qpos_len`, row-major) toward `state_opt` (the
/// optimised reduced state of frame `key_frame`) over `window` frames; returns the new
/// trajectory. `bounds` is the reduced-state box (see [`crate::terminal::terminal_bounds`]).
pub fn smooth_tail(
    humanoid: &Humanoid,
    qpos_traj: &[f64],
    key_frame: usize,
    state_opt: &[f64],
    window: usize,
    bounds: &[(f64, f64)],
    root_path: RootPath,
) -> Result<Vec<f64>> {
    let width = humanoid.kinematics.qpos_len();
    let n = humanoid.state_len();
    let frames = humanoid
        .kinematics
        .trajectory_frames("qpos_traj", qpos_traj, key_frame)?;
    if window == 0 {
        return Err(Error::invalid("window", "must be at least 1"));
    }
    crate::error::expect_len("state_opt", state_opt.len(), n)?;
    crate::error::check_finite("state_opt", state_opt)?;
    if bounds.len() != n {
        return Err(Error::shape(
            "bounds",
            format!("{n} pairs"),
            format!("{}", bounds.len()),
        ));
    }
    // The similarity moves every frame's root, the offset blend only the window's.
    let changed_from = match root_path {
        RootPath::Offset => (key_frame + 1).saturating_sub(window),
        RootPath::Similarity => 0,
    };
    for t in changed_from..frames {
        humanoid.kinematics.check_qpos(
            &format!("qpos_traj[{t}]"),
            &qpos_traj[t * width..(t + 1) * width],
        )?;
    }
    let tail = TailBlend {
        key_frame,
        state_opt,
        window,
        bounds,
        root_path,
    };
    Ok(blend_tail(humanoid, qpos_traj, &tail))
}

/// What a tail is smoothed toward and within: the inputs of [`smooth_tail`] besides the model and
/// the trajectory.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TailBlend<'a> {
    pub key_frame: usize,
    pub state_opt: &'a [f64],
    pub window: usize,
    pub bounds: &'a [(f64, f64)],
    pub root_path: RootPath,
}

/// The body of [`smooth_tail`] for inputs already checked (re-targeting checks its trajectory
/// once for all object poses).
pub(crate) fn blend_tail(humanoid: &Humanoid, qpos_traj: &[f64], tail: &TailBlend<'_>) -> Vec<f64> {
    let TailBlend {
        key_frame,
        state_opt,
        window,
        bounds,
        root_path,
    } = *tail;
    let width = humanoid.kinematics.qpos_len();
    let frames = qpos_traj.len() / width;
    let mut out = qpos_traj.to_vec();
    let mut state = vec![0.0; humanoid.state_len()];
    humanoid.reduced.from_qpos(
        &qpos_traj[key_frame * width..(key_frame + 1) * width],
        &mut state,
    );
    let mut delta: Vec<f64> = state_opt.iter().zip(&state).map(|(a, b)| a - b).collect();
    delta[YAW] = wrap_angle(delta[YAW]);
    let start = (key_frame + 1).saturating_sub(window);
    let similarity = match root_path {
        RootPath::Offset => None,
        RootPath::Similarity => RootSimilarity::mapping(
            [qpos_traj[0], qpos_traj[1]],
            [state[0], state[1]],
            [state_opt[0], state_opt[1]],
        ),
    };
    if let Some(similarity) = similarity {
        // The horizontal root path of every frame (the window's frames are rebuilt below).
        for t in 0..start {
            let (x, y) = similarity.apply(qpos_traj[t * width], qpos_traj[t * width + 1]);
            out[t * width] = x.max(bounds[0].0).min(bounds[0].1);
            out[t * width + 1] = y.max(bounds[1].0).min(bounds[1].1);
        }
    }
    let reduced = &humanoid.reduced;
    for t in start..frames {
        let alpha = blend_weight(t, key_frame, window);
        let row = &qpos_traj[t * width..(t + 1) * width];
        // One Euler decomposition per frame serves both the reduced state (yaw) and the
        // rebuilt root rotation (the frame's own roll and pitch), as in `ReducedState`.
        let (roll, pitch, yaw) = Kinematics::root_pose(row).rotation.euler_angles();
        state[..3].copy_from_slice(&row[..3]);
        state[YAW] = yaw;
        for (slot, joint) in state[YAW + 1..].iter_mut().zip(reduced.joints()) {
            *slot = row[7 + joint];
        }
        for (value, d) in state.iter_mut().zip(&delta) {
            *value += alpha * d;
        }
        if let Some(similarity) = similarity {
            (state[0], state[1]) = similarity.apply(row[0], row[1]);
        }
        project_state(&mut state, bounds);
        let target = &mut out[t * width..(t + 1) * width];
        target[..3].copy_from_slice(&state[..3]);
        let q = UnitQuaternion::from_euler_angles(roll, pitch, state[YAW]);
        Kinematics::set_root_rotation(target, &q);
        for (value, joint) in state[YAW + 1..].iter().zip(reduced.joints()) {
            target[7 + joint] = *value;
        }
    }
    out
}

/// Length of the generalised coordinates of a configuration: `[x, y, z, roll, pitch, yaw,
/// joints…]` (root rotation as ZYX-Euler angles).
fn coordinate_count(humanoid: &Humanoid) -> usize {
    6 + humanoid.kinematics.joint_count()
}

/// Indices of the angles among the generalised coordinates (differences are wrapped).
const ROOT_ANGLES: std::ops::Range<usize> = 3..6;

/// Generalised coordinates `[x, y, z, roll, pitch, yaw, joints…]` of `qpos`.
fn coordinates(qpos: &[f64], out: &mut [f64]) {
    let (roll, pitch, yaw) = Kinematics::root_pose(qpos).rotation.euler_angles();
    out[..3].copy_from_slice(&qpos[..3]);
    out[3] = roll;
    out[4] = pitch;
    out[5] = yaw;
    out[6..].copy_from_slice(&qpos[7..]);
}

/// `a − b` on generalised coordinates, root angle differences wrapped to `[−π, π)`.
fn difference(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter()
        .zip(b)
        .enumerate()
        .map(|(k, (x, y))| {
            if ROOT_ANGLES.contains(&k) {
                wrap_angle(x - y)
            } else {
                x - y
            }
        })
        .collect()
}

/// The trajectory's generalised coordinates at a fractional frame `tau` (linear between frames,
/// angle differences wrapped; clamped to the last frame).
fn coordinates_at(humanoid: &Humanoid, qpos_traj: &[f64], tau: f64, out: &mut [f64]) {
    let width = humanoid.kinematics.qpos_len();
    let frames = qpos_traj.len() / width;
    let tau = tau.max(0.0);
    let lower = (tau.floor() as usize).min(frames - 1);
    coordinates(&qpos_traj[lower * width..(lower + 1) * width], out);
    let fraction = tau - lower as f64;
    if lower + 1 < frames && fraction > 0.0 {
        let mut upper = vec![0.0; out.len()];
        coordinates(
            &qpos_traj[(lower + 1) * width..(lower + 2) * width],
            &mut upper,
        );
        let step = difference(&upper, out);
        for (value, d) in out.iter_mut().zip(step) {
            *value += fraction * d;
        }
    }
}

/// Writes the `qpos` of generalised coordinates: root yaw wrapped, joints clipped to their limits.
fn qpos_from_coordinates(humanoid: &Humanoid, coordinates: &[f64], out: &mut [f64]) {
    out[..3].copy_from_slice(&coordinates[..3]);
    let q = UnitQuaternion::from_euler_angles(
        coordinates[3],
        coordinates[4],
        wrap_angle(coordinates[5]),
    );
    Kinematics::set_root_rotation(out, &q);
    for ((slot, value), (lower, upper)) in out[7..]
        .iter_mut()
        .zip(&coordinates[6..])
        .zip(humanoid.kinematics.joint_limits())
    {
        *slot = value.max(*lower).min(*upper);
    }
}

/// A reference re-blended from the current state to a new terminal optimum
/// ([`resolve_blend`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ResolveBlend {
    /// `T' × qpos_len`, row-major, `T' = T + inserted_frames`.
    pub qpos: Vec<f64>,
    /// The frame of the new trajectory that holds the optimum (`key_frame + inserted_frames`).
    pub key_frame: usize,
    /// Frames inserted so that the blend lasts at least the requested time.
    pub inserted_frames: usize,
}

/// Re-blends a reference from the current (measured) state to a new terminal optimum — the
/// online re-solve at the walk → stance handover (issue 11 item 5).
///
/// With `g` the generalised coordinates `[x, y, z, roll, pitch, yaw, joints]` (ZYX Euler),
/// `n` = `now_frame` (fractional frames), `N` = `key_frame` and the new key frame
/// `N' = max(N, ⌈n + blend_s·fps⌉)` (at least `⌊n⌋ + 1`), so the blend lasts `D = (N' − n)/fps ≥
/// blend_s`:
/// - frames `i < n` are copied unchanged (the past);
/// - frames `n ≤ i ≤ N'`: `s = (i − n)/(N' − n)`, `α = 10s³ − 15s⁴ + 6s⁵`, the reference time
///   `τ = τ₀ + s (N − τ₀)` with `τ₀ = min(n, N)` (the remaining approach is stretched over the
///   blend; a handover after `N` holds the key frame), and
///   `g_i = g_ref(τ) + (1 − α) E + α Δ` with the current error `E = g_measured − g_ref(τ₀)` and
///   the new correction `Δ = g_optimum − g_ref(N)`;
/// - frames `i > N'` replay the reference after the key frame: `g_i = g_ref(i − S) + Δ`,
///   `S = N' − N` the inserted frames.
///
/// So the blend starts at the measured state (`s = 0`), reaches the optimum at `N'` (`s = 1`),
/// and, as `α` has zero first and second derivatives at both ends, joins the past and the
/// post-contact replay C². `g_ref` interpolates linearly between frames (angle differences
/// wrapped); rebuilt frames have the root yaw wrapped and the joints clipped to their URDF limits.
#[allow(clippy::too_many_arguments)]
pub fn resolve_blend(
    humanoid: &Humanoid,
    qpos_traj: &[f64],
    key_frame: usize,
    now_frame: f64,
    measured: &[f64],
    optimum: &[f64],
    fps: f64,
    blend_s: f64,
) -> Result<ResolveBlend> {
    let width = humanoid.kinematics.qpos_len();
    let frames = humanoid
        .kinematics
        .trajectory_frames("reference_qpos", qpos_traj, key_frame)?;
    if !(now_frame.is_finite() && now_frame >= 0.0 && now_frame <= (frames - 1) as f64) {
        return Err(Error::invalid(
            "now_frame",
            format!("must lie in [0, {}], got {now_frame}", frames - 1),
        ));
    }
    if !(fps.is_finite() && fps > 0.0) {
        return Err(Error::invalid("fps", format!("must be > 0, got {fps}")));
    }
    if !(blend_s.is_finite() && blend_s > 0.0) {
        return Err(Error::invalid(
            "blend_s",
            format!("must be > 0, got {blend_s}"),
        ));
    }
    humanoid
        .kinematics
        .check_trajectory_rows("reference_qpos", qpos_traj)?;
    humanoid.kinematics.check_qpos("measured_qpos", measured)?;
    humanoid.kinematics.check_qpos("optimum", optimum)?;
    // The blend ends on a frame at least blend_s after now (1e-9: a product that should be an
    // integer must not round up a frame).
    let end = (now_frame + blend_s * fps - 1e-9).ceil().max(0.0) as usize;
    let new_key = key_frame.max(end).max(now_frame.floor() as usize + 1);
    let inserted = new_key - key_frame;
    let total = frames + inserted;
    let count = coordinate_count(humanoid);
    let start = now_frame.min(key_frame as f64);
    let mut g = vec![0.0; count];
    coordinates_at(humanoid, qpos_traj, start, &mut g);
    let mut measured_g = vec![0.0; count];
    coordinates(measured, &mut measured_g);
    let error = difference(&measured_g, &g);
    coordinates(
        &qpos_traj[key_frame * width..(key_frame + 1) * width],
        &mut g,
    );
    let mut optimum_g = vec![0.0; count];
    coordinates(optimum, &mut optimum_g);
    let correction = difference(&optimum_g, &g);
    let mut out = vec![0.0; total * width];
    let span = new_key as f64 - now_frame;
    for i in 0..total {
        let row = &mut out[i * width..(i + 1) * width];
        if (i as f64) < now_frame {
            row.copy_from_slice(&qpos_traj[i * width..(i + 1) * width]);
            continue;
        }
        if i <= new_key {
            let s = ((i as f64 - now_frame) / span).clamp(0.0, 1.0);
            let alpha = smoothstep(s);
            coordinates_at(
                humanoid,
                qpos_traj,
                start + s * (key_frame as f64 - start),
                &mut g,
            );
            for ((value, e), d) in g.iter_mut().zip(&error).zip(&correction) {
                *value += (1.0 - alpha) * e + alpha * d;
            }
        } else {
            coordinates(
                &qpos_traj[(i - inserted) * width..(i - inserted + 1) * width],
                &mut g,
            );
            for (value, d) in g.iter_mut().zip(&correction) {
                *value += d;
            }
        }
        qpos_from_coordinates(humanoid, &g, row);
    }
    Ok(ResolveBlend {
        qpos: out,
        key_frame: new_key,
        inserted_frames: inserted,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terminal::{terminal_bounds, TerminalParams};
    use crate::test_support::{g1, random_qpos, trajectory, Lcg};

    #[test]
    fn smoothstep_is_c2_at_both_ends() {
        let h = 1e-4;
        for s in [0.0, 1.0] {
            let first = (smoothstep(s + h) - smoothstep(s - h)) / (2.0 * h);
            let second = (smoothstep(s + h) - 2.0 * smoothstep(s) + smoothstep(s - h)) / (h * h);
            assert!(
                first.abs() < 1e-6 && second.abs() < 1e-2,
                "{s}: {first} {second}"
            );
        }
        assert_eq!(smoothstep(0.0), 0.0);
        assert_eq!(smoothstep(1.0), 1.0);
    }

    #[test]
    fn weights_follow_the_appendix_window() {
        // N = 100, K = 90: window 11 … 100.
        assert_eq!(blend_weight(10, 100, 90), 0.0);
        assert_eq!(blend_weight(11, 100, 90), 0.0);
        assert!((blend_weight(12, 100, 90) - smoothstep(1.0 / 89.0)).abs() < 1e-15);
        assert_eq!(blend_weight(100, 100, 90), 1.0);
        assert_eq!(blend_weight(130, 100, 90), 1.0);
        // Short: N = 5, K = 90 → window 0 … 5.
        assert_eq!(blend_weight(0, 5, 90), 0.0);
        assert!((blend_weight(1, 5, 90) - smoothstep(0.2)).abs() < 1e-15);
        assert_eq!(blend_weight(0, 0, 90), 1.0);
    }

    #[test]
    fn key_frame_gets_the_optimum_and_early_frames_are_untouched() {
        let robot = g1();
        let mut rng = Lcg(4);
        let width = 36;
        let frames = 150;
        let traj = trajectory(frames, |_| {
            let mut q = random_qpos(&robot, &mut rng, 0.2);
            q[7 + 14] = 0.2;
            q
        });
        let bounds = terminal_bounds(&robot, &TerminalParams::default()).unwrap();
        let key = 120;
        let mut opt = robot
            .state_from_qpos(&traj[key * width..(key + 1) * width])
            .unwrap();
        for v in opt.iter_mut().skip(4) {
            *v += 0.05;
        }
        let out = smooth_tail(&robot, &traj, key, &opt, 90, &bounds, RootPath::Offset).unwrap();
        assert_eq!(&out[..31 * width], &traj[..31 * width]);
        let state = robot
            .state_from_qpos(&out[key * width..(key + 1) * width])
            .unwrap();
        for (a, b) in state.iter().zip(&opt) {
            assert!((a - b).abs() < 1e-12);
        }
    }

    /// A straight walk `p_t = p₀ + c_t u` (any monotone progress `c_t`) corrected to end at
    /// `p₀ + v` must become exactly `p₀ + c_t v` (closed form), on every frame, the walk's
    /// start included; the other coordinates keep the quintic blend.
    #[test]
    fn similarity_rescales_and_turns_a_straight_walk() {
        let robot = g1();
        let mut rng = Lcg(9);
        let width = 36;
        let frames = 150;
        let key = 120;
        let p0 = [0.3, -0.2];
        let u = [1.9, 0.3];
        let v = [1.45, 0.05];
        let progress = |t: usize| -> f64 { (t as f64 / 80.0).min(1.0).powi(2) };
        let traj = trajectory(frames, |t| {
            let mut q = random_qpos(&robot, &mut rng, 0.2);
            q[0] = p0[0] + progress(t) * u[0];
            q[1] = p0[1] + progress(t) * u[1];
            q[2] = 0.7;
            q[7 + 14] = 0.2;
            q
        });
        let bounds = terminal_bounds(&robot, &TerminalParams::default()).unwrap();
        let mut opt = robot
            .state_from_qpos(&traj[key * width..(key + 1) * width])
            .unwrap();
        opt[0] = p0[0] + v[0];
        opt[1] = p0[1] + v[1];
        opt[2] = 0.65;
        let out = smooth_tail(&robot, &traj, key, &opt, 90, &bounds, RootPath::Similarity).unwrap();
        for t in 0..frames {
            let expected = [p0[0] + progress(t) * v[0], p0[1] + progress(t) * v[1]];
            assert!((out[t * width] - expected[0]).abs() < 1e-12, "x at {t}");
            assert!((out[t * width + 1] - expected[1]).abs() < 1e-12, "y at {t}");
            let alpha = blend_weight(t, key, 90);
            assert!(
                (out[t * width + 2] - (0.7 - 0.05 * alpha)).abs() < 1e-12,
                "z at {t}"
            );
        }
        let offset = smooth_tail(&robot, &traj, key, &opt, 90, &bounds, RootPath::Offset).unwrap();
        // The offset blend leaves frames before the window alone and overshoots the optimum
        // where the raw walk has already arrived (progress 1 from frame 80 on).
        assert_eq!(offset[0], traj[0]);
        assert!(offset[90 * width] > opt[0] + 0.05);
        assert!(out[90 * width] <= opt[0] + 1e-12);
    }

    #[test]
    fn resolve_blend_starts_at_the_measurement_and_ends_at_the_optimum() {
        let robot = g1();
        let mut rng = Lcg(17);
        let width = 36;
        let frames = 120;
        let key = 80;
        let traj = trajectory(frames, |t| {
            let mut q = random_qpos(&robot, &mut rng, 0.0);
            q[0] = 0.01 * (t.min(60) as f64);
            q[7 + 15] = -0.3 - 0.005 * t as f64;
            q
        });
        let mut measured = traj[40 * width..41 * width].to_vec();
        measured[0] += 0.07;
        measured[7 + 3] += 0.1;
        let mut optimum = traj[key * width..(key + 1) * width].to_vec();
        optimum[0] += 0.07;
        optimum[7 + 16] += 0.2;
        let blend =
            resolve_blend(&robot, &traj, key, 40.0, &measured, &optimum, 30.0, 0.5).unwrap();
        assert_eq!(blend.key_frame, key);
        assert_eq!(blend.inserted_frames, 0);
        assert_eq!(&blend.qpos[..40 * width], &traj[..40 * width]);
        for (a, b) in blend.qpos[40 * width..41 * width].iter().zip(&measured) {
            assert!((a - b).abs() < 1e-12);
        }
        for (a, b) in blend.qpos[key * width..(key + 1) * width]
            .iter()
            .zip(&optimum)
        {
            assert!((a - b).abs() < 1e-12);
        }
        // A late handover: 0.5 s from frame 75 ends at frame 90, 10 frames inserted.
        let late = resolve_blend(&robot, &traj, key, 75.0, &measured, &optimum, 30.0, 0.5).unwrap();
        assert_eq!((late.key_frame, late.inserted_frames), (90, 10));
        assert_eq!(late.qpos.len(), (frames + 10) * width);
        assert!(resolve_blend(&robot, &traj, key, 200.0, &measured, &optimum, 30.0, 0.5).is_err());
        assert!(resolve_blend(&robot, &traj, key, 40.0, &measured, &optimum, 30.0, 0.0).is_err());
    }

    #[test]
    fn similarity_falls_back_to_the_offset_for_a_standing_robot() {
        assert_eq!(
            RootSimilarity::mapping([0.0, 0.0], [0.05, 0.0], [1.0, 0.0]),
            None
        );
        let map = RootSimilarity::mapping([1.0, 1.0], [2.0, 1.0], [1.0, 3.0]).unwrap();
        assert!((map.a - 0.0).abs() < 1e-15 && (map.b - 2.0).abs() < 1e-15); // k = 2, θ = 90°
        assert_eq!(map.apply(2.0, 1.0), (1.0, 3.0));
        assert!(RootPath::from_name("sideways").is_err());
        assert_eq!(
            RootPath::from_name("similarity").unwrap(),
            RootPath::Similarity
        );
    }
}
