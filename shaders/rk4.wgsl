// Fixed-step RK4 of the bearing–rotor model, one invocation per instance, with the stroboscopic
// (once-per-revolution) samples captured on the device.
//
// The host prepends a prelude that defines `real` (f32 or f64), the workgroup size WORKGROUP
// (engine::gpu::kernel::WORKGROUP, which the host's dispatch grid uses too) and the RK4 tableau
// constants RK4_A0..2, RK4_B0..3 and the stage nodes in half steps RK4_Q0..3 from the Rust
// source of truth (src/integrate/rk4.rs). The arithmetic mirrors
// src/model/equations.rs::deriv and src/integrate/fixed.rs::integrate_rev operation for operation; that CPU code is
// this kernel's twin in tests. No transcendental function is called: every phase comes from
// host-computed f64 tables (lavapipe's f64 sin/cos are garbage), and no time is accumulated.

struct Control {
    n_instances: u32,
    steps_per_rev: u32,
    // Global RK4 step indices handled by this dispatch: step_begin <= g < step_end, where step
    // g is step g % steps_per_rev of revolution g / steps_per_rev. Each invocation does at most a
    // bounded number of steps per dispatch (lavapipe caps an invocation's loop iterations).
    step_begin: u32,
    step_end: u32,
    total_revs: u32,
    transient_revs: u32,
    // Sample slot 0 of this dispatch's sample buffer holds revolution sample_rev_begin. The state
    // at the start of revolution r >= transient_revs is sampled (r = total_revs at the very end).
    sample_rev_begin: u32,
    // Offsets (in reals) of the tables inside `tables`.
    off_force_cos: u32,
    off_force_sin: u32,
    off_cage_cos: u32,
    off_cage_sin: u32,
    off_ball_cos: u32,
    off_ball_sin: u32,
    off_rev_cos: u32,
    off_rev_sin: u32,
    _pad0: u32,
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
    _p0: real,
    _p1: real,
    _p2: real,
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

const DIVERGED: f32 = 1.0e3;
const CUT_SHORT: u32 = 0xffffffffu;
// Balls per bearing, set per pipeline by the host (the table group's N_b): a constant trip count
// lets the driver unroll the ball loop.
override N_BALLS: u32 = 8u;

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
        let cb = tables[ctl.off_ball_cos + i];
        let sb = tables[ctl.off_ball_sin + i];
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

// Stage derivative at half step q of the revolution whose cage orientation is (rc, rs).
fn stage(y: S12, q: u32, rc: real, rs: real, p: Instance) -> S12 {
    let bc = tables[ctl.off_cage_cos + q];
    let bs = tables[ctl.off_cage_sin + q];
    let cc = rc * bc - rs * bs;
    let cs = rs * bc + rc * bs;
    return deriv(y, tables[ctl.off_force_cos + q], tables[ctl.off_force_sin + q], cc, cs, p);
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

@compute @workgroup_size(WORKGROUP)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>) {
    let idx = gid.x + gid.y * nwg.x * WORKGROUP;
    if (idx >= ctl.n_instances) {
        return;
    }
    let inst = instances[idx];
    let h = inst.h;
    let base = idx * 12u;
    var s = S12(
        vec4<real>(state[base], state[base + 1u], state[base + 2u], state[base + 3u]),
        vec4<real>(state[base + 4u], state[base + 5u], state[base + 6u], state[base + 7u]),
        vec4<real>(state[base + 8u], state[base + 9u], state[base + 10u], state[base + 11u]),
    );
    var bad = status[idx];
    var ld = loads[idx];
    let n = ctl.steps_per_rev;
    // The step loop's index outlives it: a driver that ends loops early leaves g short of
    // step_end, and the host must learn of it (lavapipe stops every loop of an invocation once
    // 65535 iterations in all have run, silently).
    var g = ctl.step_begin;
    for (; g < ctl.step_end; g++) {
        let rev = g / n;
        let j = g - rev * n;
        if (j == 0u && rev >= ctl.transient_revs) {
            store_sample(idx, rev, s);
        }
        let pc = tables[ctl.off_rev_cos + rev];
        let ps = tables[ctl.off_rev_sin + rev];
        let rc = inst.cage_cos0 * pc - inst.cage_sin0 * ps;
        let rs = inst.cage_sin0 * pc + inst.cage_cos0 * ps;
        let q = 2u * j;
        let k1 = stage(s, q + RK4_Q0, rc, rs, inst);
        let k2 = stage(axpy(s, h, RK4_A0, k1), q + RK4_Q1, rc, rs, inst);
        let k3 = stage(axpy(s, h, RK4_A1, k2), q + RK4_Q2, rc, rs, inst);
        let k4 = stage(axpy(s, h, RK4_A2, k3), q + RK4_Q3, rc, rs, inst);
        s = S12(
            s.a + h * (RK4_B0 * k1.a + RK4_B1 * k2.a + RK4_B2 * k3.a + RK4_B3 * k4.a),
            s.b + h * (RK4_B0 * k1.b + RK4_B1 * k2.b + RK4_B2 * k3.b + RK4_B3 * k4.b),
            s.c + h * (RK4_B0 * k1.c + RK4_B1 * k2.c + RK4_B2 * k3.c + RK4_B3 * k4.c),
        );
        if (j + 1u == n && bad == 0u && !(sane(s.a) && sane(s.b) && sane(s.c))) {
            bad = rev + 1u;
        }
        if (rev >= ctl.transient_revs) {
            // Loads at the step's end, cage at half step q + 2 of this revolution.
            let bc = tables[ctl.off_cage_cos + q + 2u];
            let bs = tables[ctl.off_cage_sin + q + 2u];
            let cc = rc * bc - rs * bs;
            let cs = rs * bc + rc * bs;
            let b = contacts(s.a.x, s.a.y, s.b.x, s.b.y, cc, cs, inst);
            let r = b.r;
            let l = b.l;
            ld.peak_f2_r = max(ld.peak_f2_r, r.fx * r.fx + r.fy * r.fy);
            ld.peak_f2_l = max(ld.peak_f2_l, l.fx * l.fx + l.fy * l.fy);
            ld.peak_q_r = max(ld.peak_q_r, r.q_max);
            ld.peak_q_l = max(ld.peak_q_l, l.q_max);
            ld.sum_fx_r += r.fx;
            ld.sum_fx_l += l.fx;
            ld.sum_fy_r += r.fy;
            ld.sum_fy_l += l.fy;
            ld.loaded_r += r.loaded;
            ld.loaded_l += l.loaded;
            ld.unloaded_r += select(0u, 1u, r.loaded == 0u);
            ld.unloaded_l += select(0u, 1u, l.loaded == 0u);
        }
    }
    loads[idx] = ld;
    if (ctl.step_end == ctl.total_revs * n && ctl.total_revs >= ctl.transient_revs) {
        store_sample(idx, ctl.total_revs, s);
    }
    for (var c = 0u; c < 4u; c++) {
        state[base + c] = s.a[c];
        state[base + 4u + c] = s.b[c];
        state[base + 8u + c] = s.c[c];
    }
    if (g != ctl.step_end) {
        bad = CUT_SHORT;
    }
    status[idx] = bad;
}
