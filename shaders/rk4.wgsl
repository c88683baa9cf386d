// Fixed-step RK4 of the bearing–rotor model, one invocation per instance, with the stroboscopic
// (once-per-revolution) samples captured on the device; in Benettin mode (PAIRS) each invocation
// also carries its instance's perturbed copy and renormalises it once a revolution; in spectrum
// mode (TANGENT) it carries K tangent vectors, advanced by the variational equations through the
// same RK4 stages, and re-orthonormalises them once a revolution (modified Gram-Schmidt).
//
// The host prepends a prelude that defines `real` (f32 or f64), the workgroup size WORKGROUP
// (engine::gpu::kernel::WORKGROUP, which the host's dispatch grid uses too), the RK4 tableau
// constants RK4_A0..2, RK4_B0..3 and the stage nodes in half steps RK4_Q0..3 from the Rust
// source of truth (src/integrate/rk4.rs), BLOCKS (integrate::pairs::BLOCKS), and for the
// pipeline's ball count N_BALLS with the ball directions BALL_COS and BALL_SIN
// (model::equations::Balls, rounded from f64): constants, so the driver unrolls the ball loop
// and folds the directions into it. The arithmetic mirrors src/model/equations.rs::deriv and
// src/integrate/fixed.rs::integrate_rev operation for operation, and the spectrum mode mirrors
// src/integrate/tangent.rs; that CPU code is this kernel's twin in tests. No transcendental function is called: every phase comes from host-computed
// f64 tables (lavapipe's f64 sin/cos are garbage), and no time is accumulated.

struct Control {
    n_instances: u32,
    steps_per_rev: u32,
    // The dispatch handles steps step_begin <= l < step_end counted from the start of revolution
    // rev_base: step l is step l % steps_per_rev of revolution rev_base + l / steps_per_rev. Step
    // indices stay small whatever the run's length (no 32-bit wrap past 2^32 steps); each
    // invocation does a bounded number of steps per dispatch (lavapipe caps an invocation's loop
    // iterations).
    rev_base: u32,
    step_begin: u32,
    step_end: u32,
    transient_revs: u32,
    // Sample slot 0 of this dispatch's sample buffer holds revolution sample_rev_begin. The state
    // at the start of revolution r >= transient_revs is sampled, and the final state when
    // ends_run is 1 (the dispatch ends the run).
    sample_rev_begin: u32,
    ends_run: u32,
    // Offsets (in reals) of the tables inside `tables`.
    off_force_cos: u32,
    off_force_sin: u32,
    off_cage_cos: u32,
    off_cage_sin: u32,
    // Benettin pairs (PAIRS): the round's first revolution, periods per block and blocks; the
    // period ending revolution r adds to block min((r - round_rev0) / per_block, n_blocks - 1).
    round_rev0: u32,
    per_block: u32,
    n_blocks: u32,
    // TANGENT: tangent vectors per instance, K.
    n_tangents: u32,
    // PAIRS: x_p of the reference at the start of each of the round's first dense_steps steps
    // goes to `tangents` (instance-major, dense_steps values an instance); 0: none.
    dense_steps: u32,
    // To a multiple of 16 bytes, as uniform layouts on every backend (std140 on GL) want.
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
};

// One instance's inputs: its step, phases and every model constant (a mirror of model::Consts),
// so that any model value can vary across the ensemble. Read once into registers.
struct Instance {
    h: real,          // step, s
    a_unb: real,      // e ω², m/s²
    gamma: real,      // clearance, m
    cage_cos0: real,  // cos/sin of the cage phase at t = 0
    cage_sin0: real,
    inv_m_r: real,    // 1/kg
    inv_m_l: real,
    inv_m_p: real,
    k: real,          // N/m
    c_p: real,        // N·s/m
    c_b: real,
    k_b: real,        // N/m^1.5
    g: real,          // m/s²
    // Benettin pairs and spectra only: the scales of displacements (m) and velocities (m/s)
    // that make a separation (a tangent vector) dimensionless, and for pairs the scaled
    // separation d0 kept after each renormalisation.
    scale_x: real,
    scale_v: real,
    d0: real,
};

// Bearing-load totals of one instance over the record window (a mirror of
// engine::gpu::kernel::GpuLoads; CPU twin integrate::loads::LaneLoads): peak |f|² (N²) and
// peak ball load (N), Σ f_x and Σ f_y (N), Σ loaded balls, and instants with no ball loaded, for
// the right (_r) and left (_l) bearing, at every step end of the record window.
struct Loads {
    peak_f2_r: real,
    peak_f2_l: real,
    peak_q_r: real,
    peak_q_l: real,
    sum_fx_r: real,
    sum_fx_l: real,
    sum_fy_r: real,
    sum_fy_l: real,
    loaded_r: u32,
    loaded_l: u32,
    unloaded_r: u32,
    unloaded_l: u32,
};

@group(0) @binding(0) var<uniform> ctl: Control;
@group(0) @binding(1) var<storage, read> tables: array<real>;
@group(0) @binding(2) var<storage, read> instances: array<Instance>;
@group(0) @binding(3) var<storage, read_write> state: array<real>;
@group(0) @binding(4) var<storage, read_write> samples: array<real>;
// 0 while sane; CUT_SHORT when the invocation ended before step_end; else 1 + the revolution
// in which the state left |s| < DIVERGED (host checks too).
@group(0) @binding(5) var<storage, read_write> status: array<u32>;
@group(0) @binding(6) var<storage, read_write> loads: array<Loads>;
// cos/sin of the cage phase at the start of revolutions rev_base, rev_base + 1, … (interleaved),
// written by the host for each dispatch from f64.
@group(0) @binding(7) var<storage, read> revs: array<real>;
// PAIRS: per instance and block, the product of the period stretches d/d0 as (m, e), the
// product being m·2^(32e): no logarithm on the device (see integrate::pairs::log_of_product).
// TANGENT: per instance, exponent j and block b, the product of that revolution's |R_jj| as
// (m, e), at slot (idx·K + j)·BLOCKS + b.
@group(0) @binding(8) var<storage, read_write> blocks: array<real>;
// TANGENT: the K tangent vectors of each instance (m, m/s), vector j of instance idx at
// (idx·K + j)·12, in state order; between revolutions they are orthogonal in scaled
// coordinates. PAIRS with ctl.dense_steps > 0: the references' dense window (x_p, m), value d
// of instance idx at idx·dense_steps + d, kept on the device until the round's end (the host
// reads it back in groups of instances); no other binding, so the kernel stays within the
// storage buffers every backend offers.
@group(0) @binding(9) var<storage, read_write> tangents: array<real>;

const DIVERGED: f32 = 1.0e3;
const CUT_SHORT: u32 = 0xffffffffu;
// Benettin mode: instance idx integrates its reference state idx and its perturbed copy
// n_instances + idx, renormalises the pair after every period, multiplies the stretch into its
// block, and samples the reference (and, for the round's first ctl.dense_steps steps, the
// reference's x_p at every step); no loads. A constant, so the other mode compiles away.
override PAIRS: bool = false;
// Dense mode: x_p at the start of every step of the window goes to `samples` (step-major: step
// l − step_begin of all instances, then the next), for the spectra; no stroboscopic samples, no
// loads.
override DENSE: bool = false;
// Spectrum mode: instance idx integrates its state and its ctl.n_tangents tangent vectors;
// after every period the vectors are re-orthonormalised and each |R_jj| multiplied into its
// block; no samples, no loads.
override TANGENT: bool = false;
const TWO32: f32 = 4294967296.0;

// The 12-state lives in three vec4s so that no function-local array is indexed: lavapipe (and
// some GPU compilers) keep indexed arrays in memory. Components, in state order:
// a = (x_R, y_R, x_p, y_p), b = (x_L, y_L, ẋ_R, ẏ_R), c = (ẋ_p, ẏ_p, ẋ_L, ẏ_L).
struct S12 {
    a: vec4<real>,
    b: vec4<real>,
    c: vec4<real>,
};

// The contact of one bearing with its journal, cage orientation (cc, cs): resultant force (N),
// largest ball load (N) and loaded balls.
struct Contact {
    fx: real,
    fy: real,
    q_max: real,
    loaded: u32,
};

// Both bearings, right (r) and left (l).
struct Bearings {
    r: Contact,
    l: Contact,
};

// The contact law (paper eq. 12), the kernel's one copy: model::equations::contacts is its CPU
// twin, operation for operation. Both journals share each ball's direction; deriv uses only the
// forces, and the compiler drops the load terms there.
fn contacts(xr: real, yr: real, xl: real, yl: real, cc: real, cs: real, p: Instance) -> Bearings {
    var k = Bearings(Contact(real(0.0), real(0.0), real(0.0), 0u), Contact(real(0.0), real(0.0), real(0.0), 0u));
    for (var i = 0u; i < N_BALLS; i++) {
        let cb = BALL_COS[i];
        let sb = BALL_SIN[i];
        let ci = cc * cb - cs * sb;
        let si = cs * cb + cc * sb;
        let dr = max(xr * ci + yr * si - p.gamma, real(0.0));
        let qr = p.k_b * (dr * sqrt(dr));
        k.r.fx -= qr * ci;
        k.r.fy -= qr * si;
        k.r.q_max = max(k.r.q_max, qr);
        k.r.loaded += select(0u, 1u, dr > real(0.0));
        let dl = max(xl * ci + yl * si - p.gamma, real(0.0));
        let ql = p.k_b * (dl * sqrt(dl));
        k.l.fx -= ql * ci;
        k.l.fy -= ql * si;
        k.l.q_max = max(k.l.q_max, ql);
        k.l.loaded += select(0u, 1u, dl > real(0.0));
    }
    return k;
}

fn deriv(s: S12, fc: real, fs: real, cc: real, cs: real, p: Instance) -> S12 {
    let xr = s.a.x;
    let yr = s.a.y;
    let xp = s.a.z;
    let yp = s.a.w;
    let xl = s.b.x;
    let yl = s.b.y;
    let f = contacts(xr, yr, xl, yl, cc, cs, p);
    let k = p.k;
    let vxr = s.b.z;
    let vyr = s.b.w;
    let vxp = s.c.x;
    let vyp = s.c.y;
    let vxl = s.c.z;
    let vyl = s.c.w;
    let axr = (f.r.fx - p.c_b * vxr - k * (xr - xp)) * p.inv_m_r;
    let ayr = (f.r.fy - p.c_b * vyr - k * (yr - yp)) * p.inv_m_r - p.g;
    let axp = p.a_unb * fc - (p.c_p * vxp + k * ((xp - xr) + (xp - xl))) * p.inv_m_p;
    let ayp = p.a_unb * fs - (p.c_p * vyp + k * ((yp - yr) + (yp - yl))) * p.inv_m_p - p.g;
    let axl = (f.l.fx - p.c_b * vxl - k * (xl - xp)) * p.inv_m_l;
    let ayl = (f.l.fy - p.c_b * vyl - k * (yl - yp)) * p.inv_m_l - p.g;
    return S12(vec4<real>(vxr, vyr, vxp, vyp), vec4<real>(vxl, vyl, axr, ayr), vec4<real>(axp, ayp, axl, ayl));
}

// The cage orientation (cos, sin) at half step q of the revolution whose cage orientation is
// (rc, rs) at its start.
fn cage_at(q: u32, rc: real, rs: real) -> vec2<real> {
    let bc = tables[ctl.off_cage_cos + q];
    let bs = tables[ctl.off_cage_sin + q];
    return vec2<real>(rc * bc - rs * bs, rs * bc + rc * bs);
}

// Stage derivative at half step q of the revolution whose cage orientation is (rc, rs).
fn stage(y: S12, q: u32, rc: real, rs: real, p: Instance) -> S12 {
    let c = cage_at(q, rc, rs);
    return deriv(y, tables[ctl.off_force_cos + q], tables[ctl.off_force_sin + q], c.x, c.y, p);
}

// y + (h·a)·k, element-wise in the CPU twin's order: y[i] + h * a * k[i].
fn axpy(y: S12, h: real, a: real, k: S12) -> S12 {
    let ha = h * a;
    return S12(y.a + ha * k.a, y.b + ha * k.b, y.c + ha * k.c);
}

// Samples are slot-major (all instances' sample of one revolution, then the next), so that the
// samples of a window are one contiguous range to copy back and neighbouring invocations write
// neighbouring memory.
fn store_sample(idx: u32, rev: u32, s: S12) {
    let base = ((rev - ctl.sample_rev_begin) * ctl.n_instances + idx) * 12u;
    for (var c = 0u; c < 4u; c++) {
        samples[base + c] = s.a[c];
        samples[base + 4u + c] = s.b[c];
        samples[base + 8u + c] = s.c[c];
    }
}

fn sane(v: vec4<real>) -> bool {
    // Written so that NaN fails: !(|x| < limit).
    return all(abs(vec4<f32>(v)) < vec4<f32>(DIVERGED));
}

// y + h·(B0 k1 + B1 k2 + B2 k3 + B3 k4), the RK4 update.
fn combine(y: S12, h: real, k1: S12, k2: S12, k3: S12, k4: S12) -> S12 {
    return S12(
        y.a + h * (RK4_B0 * k1.a + RK4_B1 * k2.a + RK4_B2 * k3.a + RK4_B3 * k4.a),
        y.b + h * (RK4_B0 * k1.b + RK4_B1 * k2.b + RK4_B2 * k3.b + RK4_B3 * k4.b),
        y.c + h * (RK4_B0 * k1.c + RK4_B1 * k2.c + RK4_B2 * k3.c + RK4_B3 * k4.c),
    );
}

// One RK4 step and the states at its stages 2-4 (stage 1 is the step's start), which the
// tangent vectors' step evaluates the contact stiffness at; a caller that uses only `next` has
// the rest compiled away.
struct Step {
    next: S12,
    y2: S12,
    y3: S12,
    y4: S12,
};

// One RK4 step from s: step j of its revolution (q = 2j), cage orientation (rc, rs) at the
// revolution's start.
fn rk4_step(s: S12, q: u32, rc: real, rs: real, p: Instance) -> Step {
    let h = p.h;
    let k1 = stage(s, q + RK4_Q0, rc, rs, p);
    let y2 = axpy(s, h, RK4_A0, k1);
    let k2 = stage(y2, q + RK4_Q1, rc, rs, p);
    let y3 = axpy(s, h, RK4_A1, k2);
    let k3 = stage(y3, q + RK4_Q2, rc, rs, p);
    let y4 = axpy(s, h, RK4_A2, k3);
    let k4 = stage(y4, q + RK4_Q3, rc, rs, p);
    return Step(combine(s, h, k1, k2, k3, k4), y2, y3, y4);
}

fn rk4(s: S12, q: u32, rc: real, rs: real, p: Instance) -> S12 {
    return rk4_step(s, q, rc, rs, p).next;
}

// The contact stiffness of both bearings at state y, cage orientation c: per bearing
// (∂²/∂x², ∂²/∂x∂y, ∂²/∂y²) of the contact potential, N/m (model::equations::contact_stiffness,
// twin integrate::tangent::stiffness).
struct Stiffness {
    r: vec3<real>,
    l: vec3<real>,
};

fn stiffness(y: S12, c: vec2<real>, p: Instance) -> Stiffness {
    var k = Stiffness(vec3<real>(real(0.0)), vec3<real>(real(0.0)));
    for (var i = 0u; i < N_BALLS; i++) {
        let cb = BALL_COS[i];
        let sb = BALL_SIN[i];
        let ci = c.x * cb - c.y * sb;
        let si = c.y * cb + c.x * sb;
        let dr = max(y.a.x * ci + y.a.y * si - p.gamma, real(0.0));
        let wr = real(1.5) * p.k_b * sqrt(dr);
        k.r += vec3<real>(wr * ci * ci, wr * ci * si, wr * si * si);
        let dl = max(y.b.x * ci + y.b.y * si - p.gamma, real(0.0));
        let wl = real(1.5) * p.k_b * sqrt(dl);
        k.l += vec3<real>(wl * ci * ci, wl * ci * si, wl * si * si);
    }
    return k;
}

// The variational equations J·v at a state of contact stiffness k (model::equations::tangent).
fn tangent(v: S12, k: Stiffness, p: Instance) -> S12 {
    let xr = v.a.x;
    let yr = v.a.y;
    let xp = v.a.z;
    let yp = v.a.w;
    let xl = v.b.x;
    let yl = v.b.y;
    let vxr = v.b.z;
    let vyr = v.b.w;
    let vxp = v.c.x;
    let vyp = v.c.y;
    let vxl = v.c.z;
    let vyl = v.c.w;
    let kk = p.k;
    let axr = (-(k.r.x * xr + k.r.y * yr) - p.c_b * vxr - kk * (xr - xp)) * p.inv_m_r;
    let ayr = (-(k.r.y * xr + k.r.z * yr) - p.c_b * vyr - kk * (yr - yp)) * p.inv_m_r;
    let axp = -(p.c_p * vxp + kk * ((xp - xr) + (xp - xl))) * p.inv_m_p;
    let ayp = -(p.c_p * vyp + kk * ((yp - yr) + (yp - yl))) * p.inv_m_p;
    let axl = (-(k.l.x * xl + k.l.y * yl) - p.c_b * vxl - kk * (xl - xp)) * p.inv_m_l;
    let ayl = (-(k.l.y * xl + k.l.z * yl) - p.c_b * vyl - kk * (yl - yp)) * p.inv_m_l;
    return S12(vec4<real>(vxr, vyr, vxp, vyp), vec4<real>(vxl, vyl, axr, ayr), vec4<real>(axp, ayp, axl, ayl));
}

fn load_tangent(at: u32) -> S12 {
    let b = at * 12u;
    return S12(
        vec4<real>(tangents[b], tangents[b + 1u], tangents[b + 2u], tangents[b + 3u]),
        vec4<real>(tangents[b + 4u], tangents[b + 5u], tangents[b + 6u], tangents[b + 7u]),
        vec4<real>(tangents[b + 8u], tangents[b + 9u], tangents[b + 10u], tangents[b + 11u]),
    );
}

fn store_tangent(at: u32, v: S12) {
    let b = at * 12u;
    for (var c = 0u; c < 4u; c++) {
        tangents[b + c] = v.a[c];
        tangents[b + 4u + c] = v.b[c];
        tangents[b + 8u + c] = v.c[c];
    }
}

// Moves instance idx's tangent vectors through the RK4 step that took state s to st.next (step
// j of its revolution, q = 2j): the variational equations are linear in v, so each stage needs
// only the contact stiffness at that stage's state, computed once for all K vectors.
fn tangent_step(idx: u32, s: S12, st: Step, q: u32, rc: real, rs: real, p: Instance) {
    let h = p.h;
    let k1 = stiffness(s, cage_at(q + RK4_Q0, rc, rs), p);
    let k2 = stiffness(st.y2, cage_at(q + RK4_Q1, rc, rs), p);
    let k3 = stiffness(st.y3, cage_at(q + RK4_Q2, rc, rs), p);
    let k4 = stiffness(st.y4, cage_at(q + RK4_Q3, rc, rs), p);
    for (var j = 0u; j < ctl.n_tangents; j++) {
        let at = idx * ctl.n_tangents + j;
        let v = load_tangent(at);
        let t1 = tangent(v, k1, p);
        let t2 = tangent(axpy(v, h, RK4_A0, t1), k2, p);
        let t3 = tangent(axpy(v, h, RK4_A1, t2), k3, p);
        let t4 = tangent(axpy(v, h, RK4_A2, t3), k4, p);
        store_tangent(at, combine(v, h, t1, t2, t3, t4));
    }
}

// Re-orthonormalises instance idx's tangent vectors by modified Gram-Schmidt in scaled
// coordinates (the R of a QR factorisation, column by column) and multiplies each |R_jj| into
// block b of exponent j; false if a vector collapsed or blew up (NaN included).
fn orthonormalise(idx: u32, b: u32, p: Instance) -> bool {
    let n = ctl.n_tangents;
    let vx = vec4<real>(p.scale_x, p.scale_x, p.scale_v, p.scale_v);
    // Pass 1: vector j becomes q_j, scaled.
    for (var j = 0u; j < n; j++) {
        let u = load_tangent(idx * n + j);
        var w = S12(u.a / p.scale_x, u.b / vx, u.c / p.scale_v);
        for (var i = 0u; i < j; i++) {
            let qi = load_tangent(idx * n + i);
            let d = dot(qi.a, w.a) + dot(qi.b, w.b) + dot(qi.c, w.c);
            w = S12(w.a - d * qi.a, w.b - d * qi.b, w.c - d * qi.c);
        }
        let r = sqrt(dot(w.a, w.a) + dot(w.b, w.b) + dot(w.c, w.c));
        if (!(r > real(0.0) && r < real(1.0e30))) {
            return false;
        }
        stretch((idx * n + j) * BLOCKS + b, r);
        store_tangent(idx * n + j, S12(w.a / r, w.b / r, w.c / r));
    }
    // Pass 2: back to state units.
    for (var j = 0u; j < n; j++) {
        let q = load_tangent(idx * n + j);
        store_tangent(idx * n + j, S12(q.a * p.scale_x, q.b * vx, q.c * p.scale_v));
    }
    return true;
}

fn load_state(i: u32) -> S12 {
    let b = i * 12u;
    return S12(
        vec4<real>(state[b], state[b + 1u], state[b + 2u], state[b + 3u]),
        vec4<real>(state[b + 4u], state[b + 5u], state[b + 6u], state[b + 7u]),
        vec4<real>(state[b + 8u], state[b + 9u], state[b + 10u], state[b + 11u]),
    );
}

fn store_state(i: u32, s: S12) {
    let b = i * 12u;
    for (var c = 0u; c < 4u; c++) {
        state[b + c] = s.a[c];
        state[b + 4u + c] = s.b[c];
        state[b + 8u + c] = s.c[c];
    }
}

// Multiplies the stretch r into the product (m, e) of block slot k (rescaling by 2^±32, exact).
fn stretch(k: u32, r: real) {
    var m = blocks[2u * k] * r;
    var e = blocks[2u * k + 1u];
    if (m > real(TWO32)) {
        m *= real(1.0 / TWO32);
        e += real(1.0);
    } else if (m < real(1.0 / TWO32)) {
        m *= real(TWO32);
        e -= real(1.0);
    }
    blocks[2u * k] = m;
    blocks[2u * k + 1u] = e;
}

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let idx = gid.x + gid.y * nwg.x * WORKGROUP;
    if (idx >= ctl.n_instances) {
        return;
    }
    let inst = instances[idx];
    var s = load_state(idx);
    // PAIRS: the perturbed copy (otherwise unused, and compiled away).
    var t = s;
    if (PAIRS) {
        t = load_state(ctl.n_instances + idx);
    }
    var bad = status[idx];
    var ld = loads[idx];
    let n = ctl.steps_per_rev;
    // The step loop's index outlives it: a driver that ends loops early leaves l short of
    // step_end, and the host must learn of it (lavapipe stops every loop of an invocation once
    // 65535 iterations in all have run, silently).
    var l = ctl.step_begin;
    for (; l < ctl.step_end; l++) {
        let lr = l / n;
        let rev = ctl.rev_base + lr;
        let j = l - lr * n;
        if (j == 0u && rev >= ctl.transient_revs) {
            store_sample(idx, rev, s);
        }
        let pc = revs[2u * lr];
        let ps = revs[2u * lr + 1u];
        let rc = inst.cage_cos0 * pc - inst.cage_sin0 * ps;
        let rs = inst.cage_sin0 * pc + inst.cage_cos0 * ps;
        let q = 2u * j;
        if (DENSE) {
            samples[(l - ctl.step_begin) * ctl.n_instances + idx] = s.a.z;
        }
        if (PAIRS && ctl.dense_steps > 0u) {
            // The reference integrates as in DENSE mode, so the window is the one a dense run
            // from the round's start would capture.
            let d = (rev - ctl.round_rev0) * n + j;
            if (d < ctl.dense_steps) {
                tangents[idx * ctl.dense_steps + d] = s.a.z;
            }
        }
        if (TANGENT) {
            let st = rk4_step(s, q, rc, rs, inst);
            if (bad == 0u) {
                tangent_step(idx, s, st, q, rc, rs, inst);
            }
            s = st.next;
        } else {
            s = rk4(s, q, rc, rs, inst);
        }
        if (PAIRS) {
            t = rk4(t, q, rc, rs, inst);
        }
        if (j + 1u == n && bad == 0u) {
            if (!(sane(s.a) && sane(s.b) && sane(s.c))) {
                bad = rev + 1u;
            }
            if (PAIRS && bad == 0u) {
                // Renormalise as integrate::pairs::Pairs::renormalise does, in this precision.
                let vx = vec4<real>(inst.scale_x, inst.scale_x, inst.scale_v, inst.scale_v);
                let da = (t.a - s.a) / inst.scale_x;
                let db = (t.b - s.b) / vx;
                let dc = (t.c - s.c) / inst.scale_v;
                let d = sqrt(dot(da, da) + dot(db, db) + dot(dc, dc));
                // Written so that NaN fails.
                if (!(d > real(0.0) && d < real(1.0e30))) {
                    bad = rev + 1u;
                } else {
                    let k = min((rev - ctl.round_rev0) / ctl.per_block, ctl.n_blocks - 1u);
                    stretch(idx * BLOCKS + k, d / inst.d0);
                    let f = inst.d0 / d;
                    t = S12(s.a + (t.a - s.a) * f, s.b + (t.b - s.b) * f, s.c + (t.c - s.c) * f);
                }
            }
            if (TANGENT && bad == 0u) {
                let b = min((rev - ctl.round_rev0) / ctl.per_block, ctl.n_blocks - 1u);
                if (!orthonormalise(idx, b, inst)) {
                    bad = rev + 1u;
                }
            }
        }
        if (!PAIRS && !DENSE && !TANGENT && rev >= ctl.transient_revs) {
            // Loads at the step's end, cage at half step q + 2 of this revolution.
            let bc = tables[ctl.off_cage_cos + q + 2u];
            let bs = tables[ctl.off_cage_sin + q + 2u];
            let cc = rc * bc - rs * bs;
            let cs = rs * bc + rc * bs;
            let b = contacts(s.a.x, s.a.y, s.b.x, s.b.y, cc, cs, inst);
            let r = b.r;
            let lf = b.l;
            ld.peak_f2_r = max(ld.peak_f2_r, r.fx * r.fx + r.fy * r.fy);
            ld.peak_f2_l = max(ld.peak_f2_l, lf.fx * lf.fx + lf.fy * lf.fy);
            ld.peak_q_r = max(ld.peak_q_r, r.q_max);
            ld.peak_q_l = max(ld.peak_q_l, lf.q_max);
            ld.sum_fx_r += r.fx;
            ld.sum_fx_l += lf.fx;
            ld.sum_fy_r += r.fy;
            ld.sum_fy_l += lf.fy;
            ld.loaded_r += r.loaded;
            ld.loaded_l += lf.loaded;
            ld.unloaded_r += select(0u, 1u, r.loaded == 0u);
            ld.unloaded_l += select(0u, 1u, lf.loaded == 0u);
        }
    }
    if (!PAIRS && !DENSE && !TANGENT) {
        loads[idx] = ld;
    }
    if (ctl.ends_run == 1u) {
        store_sample(idx, ctl.rev_base + ctl.step_end / n, s);
    }
    store_state(idx, s);
    if (PAIRS) {
        store_state(ctl.n_instances + idx, t);
    }
    if (l != ctl.step_end) {
        bad = CUT_SHORT;
    }
    status[idx] = bad;
}
