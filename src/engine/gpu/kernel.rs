//! The GPU kernel's interface: the `#[repr(C)]` mirrors of the WGSL structs (units in their docs,
//! layouts pinned against naga's reflection of the shader) and the kernel source with its
//! generated prelude (precision and the RK4 tableau from integrate::rk4).

#![allow(
    unsafe_code,
    reason = "bytemuck's Pod and Zeroable are unsafe impls for the generic mirrors"
)]

use crate::integrate::pairs::BLOCKS;
use crate::integrate::rk4::{RK4_A, RK4_B, RK4_C_HALF_STEPS};
use crate::model::equations::Balls;
use crate::model::real::Scalar;
use bytemuck::{Pod, Zeroable};

/// Invocations per workgroup: the shader's @workgroup_size, through the prelude's WORKGROUP.
pub const WORKGROUP: u32 = 64;

/// Dispatch control block (WGSL `Control`, a uniform). All fields are counts or indices.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct Control {
    pub n_instances: u32,
    pub steps_per_rev: u32,
    /// Revolution at which the dispatch's step count starts (the revolution of its first step).
    pub rev_base: u32,
    /// First step handled, counted from the start of revolution `rev_base`.
    pub step_begin: u32,
    /// One past the last step handled, counted the same way.
    pub step_end: u32,
    pub transient_revs: u32,
    /// Revolution index whose sample goes to slot 0 of the sample buffer.
    pub sample_rev_begin: u32,
    /// 1 when the dispatch ends the run and samples the final state.
    pub ends_run: u32,
    /// Offsets, in reals, of the tables within the table buffer.
    pub off_force_cos: u32,
    pub off_force_sin: u32,
    pub off_cage_cos: u32,
    pub off_cage_sin: u32,
    /// Benettin pairs: the round's first revolution, periods per block, blocks in the round.
    pub round_rev0: u32,
    pub per_block: u32,
    pub n_blocks: u32,
    /// Spectrum mode: tangent vectors per instance (K).
    pub n_tangents: u32,
    /// Benettin pairs: steps from the round's start whose reference x_p is kept (the dense
    /// window), 0 for none.
    pub dense_steps: u32,
    /// To a multiple of 16 bytes (uniform layouts, std140 on GL).
    pub _pad: [u32; 3],
}

/// Per-instance inputs (WGSL `Instance`): step h in s, unbalance acceleration e·ω² in m/s²,
/// clearance γ in m, cos/sin of the cage phase at t = 0 (dimensionless), then every model
/// constant so that any of them can vary across an ensemble: 1/m_R, 1/m_L, 1/m_p in 1/kg, k in
/// N/m, c_p and c_b in N·s/m, k_b in N/m^1.5, g in m/s²; for Benettin pairs the displacement
/// scale in m, the velocity scale in m/s and the dimensionless separation d0 (zero otherwise).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuInstance<E> {
    pub h: E,
    pub a_unb: E,
    pub gamma: E,
    pub cage_cos0: E,
    pub cage_sin0: E,
    pub inv_m_r: E,
    pub inv_m_l: E,
    pub inv_m_p: E,
    pub k: E,
    pub c_p: E,
    pub c_b: E,
    pub k_b: E,
    pub g: E,
    pub scale_x: E,
    pub scale_v: E,
    pub d0: E,
}

// SAFETY: a repr(C) struct of one float type with no implicit padding (all fields the same size).
unsafe impl Zeroable for GpuInstance<f32> {}
unsafe impl Pod for GpuInstance<f32> {}
unsafe impl Zeroable for GpuInstance<f64> {}
unsafe impl Pod for GpuInstance<f64> {}

/// Bearing-load totals of one instance over the record window (WGSL `Loads`), right (`_r`) and
/// left (`_l`) bearing: peak |f|² in N², peak single-ball load in N, Σ f_x and Σ f_y in N over
/// the step ends of the record window, Σ loaded balls and the count of step ends with no ball
/// loaded (dimensionless counts). Zero-initialised; the kernel accumulates dispatch by dispatch.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuLoads<E> {
    pub peak_f2_r: E,
    pub peak_f2_l: E,
    pub peak_q_r: E,
    pub peak_q_l: E,
    pub sum_fx_r: E,
    pub sum_fx_l: E,
    pub sum_fy_r: E,
    pub sum_fy_l: E,
    pub loaded_r: u32,
    pub loaded_l: u32,
    pub unloaded_r: u32,
    pub unloaded_l: u32,
}

// SAFETY: repr(C); eight reals then four u32, so there is no padding for f32 (48 bytes) or f64
// (80 bytes, a multiple of its 8-byte alignment). The layout test pins both.
unsafe impl Zeroable for GpuLoads<f32> {}
unsafe impl Pod for GpuLoads<f32> {}
unsafe impl Zeroable for GpuLoads<f64> {}
unsafe impl Pod for GpuLoads<f64> {}

/// Kernel precision types that have GPU mirrors.
pub trait GpuReal: Scalar + Pod {
    const WGSL: &'static str;
    /// A WGSL literal that converts to exactly this value.
    fn literal(v: f64) -> String;
    fn instance_bytes(v: &[GpuInstance<Self>]) -> &[u8];
    fn loads_from_bytes(b: &[u8]) -> &[GpuLoads<Self>];
}
impl GpuReal for f32 {
    const WGSL: &'static str = "f32";
    fn instance_bytes(v: &[GpuInstance<Self>]) -> &[u8] {
        bytemuck::cast_slice(v)
    }
    fn literal(v: f64) -> String {
        format!("{:e}", v as f32)
    }
    fn loads_from_bytes(b: &[u8]) -> &[GpuLoads<Self>] {
        bytemuck::cast_slice(b)
    }
}
impl GpuReal for f64 {
    const WGSL: &'static str = "f64";
    fn instance_bytes(v: &[GpuInstance<Self>]) -> &[u8] {
        bytemuck::cast_slice(v)
    }
    fn literal(v: f64) -> String {
        format!("{v:e}")
    }
    fn loads_from_bytes(b: &[u8]) -> &[GpuLoads<Self>] {
        bytemuck::cast_slice(b)
    }
}

/// The kernel source for `n_balls` balls per bearing: a generated prelude (precision, workgroup
/// size, RK4 tableau from integrate::rk4, Benettin blocks, the ball count and directions) +
/// rk4.wgsl.
pub fn shader_source<E: GpuReal>(n_balls: u32) -> String {
    let mut p = format!(
        "alias real = {};\nconst WORKGROUP: u32 = {WORKGROUP}u;\nconst BLOCKS: u32 = {BLOCKS}u;\n",
        E::WGSL
    );
    let balls = Balls::<f64>::new(n_balls);
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("real({})", E::literal(*x)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    p += &format!("const N_BALLS: u32 = {n_balls}u;\n");
    p += &format!(
        "const BALL_COS = array<real, {n_balls}>({});\n",
        list(&balls.cos[..balls.n])
    );
    p += &format!(
        "const BALL_SIN = array<real, {n_balls}>({});\n",
        list(&balls.sin[..balls.n])
    );
    for (i, a) in RK4_A.iter().enumerate() {
        p += &format!("const RK4_A{i}: real = real({});\n", E::literal(*a));
    }
    for (i, b) in RK4_B.iter().enumerate() {
        p += &format!("const RK4_B{i}: real = real({});\n", E::literal(*b));
    }
    for (i, q) in RK4_C_HALF_STEPS.iter().enumerate() {
        p += &format!("const RK4_Q{i}: u32 = {q}u;\n");
    }
    p + include_str!("../../../shaders/rk4.wgsl")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::mem::{offset_of, size_of};

    /// Member offsets and size of a struct in the composed WGSL, from naga's front end.
    fn wgsl_layout(source: &str, name: &str) -> (Vec<(String, u32)>, u32) {
        let module = wgpu::naga::front::wgsl::parse_str(source).expect("kernel parses");
        for (_, ty) in module.types.iter() {
            if ty.name.as_deref() == Some(name)
                && let wgpu::naga::TypeInner::Struct { members, span } = &ty.inner
            {
                return (
                    members
                        .iter()
                        .map(|m| (m.name.clone().unwrap(), m.offset))
                        .collect(),
                    *span,
                );
            }
        }
        panic!("struct {name} not in shader");
    }

    #[test]
    fn control_layout_is_pinned_and_matches_wgsl() {
        assert_eq!(size_of::<Control>(), 80);
        assert_eq!(offset_of!(Control, dense_steps), 64);
        assert_eq!(offset_of!(Control, step_begin), 12);
        assert_eq!(offset_of!(Control, sample_rev_begin), 24);
        assert_eq!(offset_of!(Control, off_cage_sin), 44);
        assert_eq!(offset_of!(Control, n_blocks), 56);
        for src in [shader_source::<f32>(8), shader_source::<f64>(8)] {
            let (members, span) = wgsl_layout(&src, "Control");
            assert_eq!(span as usize, size_of::<Control>());
            for (i, (name, off)) in members.iter().enumerate() {
                if !name.starts_with("_pad") {
                    assert_eq!(*off as usize, 4 * i, "{name}");
                }
            }
        }
    }

    #[test]
    fn instance_layout_is_pinned_and_matches_wgsl() {
        assert_eq!(size_of::<GpuInstance<f32>>(), 64);
        assert_eq!(size_of::<GpuInstance<f64>>(), 128);
        assert_eq!(offset_of!(GpuInstance<f64>, gamma), 16);
        assert_eq!(offset_of!(GpuInstance<f32>, cage_sin0), 16);
        assert_eq!(offset_of!(GpuInstance<f64>, k_b), 88);
        let rust = [
            offset_of!(GpuInstance<f32>, h),
            offset_of!(GpuInstance<f32>, a_unb),
            offset_of!(GpuInstance<f32>, gamma),
            offset_of!(GpuInstance<f32>, cage_cos0),
            offset_of!(GpuInstance<f32>, cage_sin0),
            offset_of!(GpuInstance<f32>, inv_m_r),
            offset_of!(GpuInstance<f32>, inv_m_l),
            offset_of!(GpuInstance<f32>, inv_m_p),
            offset_of!(GpuInstance<f32>, k),
            offset_of!(GpuInstance<f32>, c_p),
            offset_of!(GpuInstance<f32>, c_b),
            offset_of!(GpuInstance<f32>, k_b),
            offset_of!(GpuInstance<f32>, g),
            offset_of!(GpuInstance<f32>, scale_x),
            offset_of!(GpuInstance<f32>, scale_v),
            offset_of!(GpuInstance<f32>, d0),
        ];
        for (src, e) in [
            (shader_source::<f32>(8), 4usize),
            (shader_source::<f64>(8), 8),
        ] {
            let (m, span) = wgsl_layout(&src, "Instance");
            assert_eq!(span as usize, 16 * e);
            let names: Vec<&str> = m.iter().map(|x| x.0.as_str()).collect();
            assert_eq!(
                names,
                [
                    "h",
                    "a_unb",
                    "gamma",
                    "cage_cos0",
                    "cage_sin0",
                    "inv_m_r",
                    "inv_m_l",
                    "inv_m_p",
                    "k",
                    "c_p",
                    "c_b",
                    "k_b",
                    "g",
                    "scale_x",
                    "scale_v",
                    "d0"
                ]
            );
            assert_eq!(
                m.iter().map(|x| x.1 as usize).collect::<Vec<_>>(),
                rust.map(|o| o / 4 * e)
            );
        }
    }

    #[test]
    fn loads_layout_is_pinned_and_matches_wgsl() {
        assert_eq!(size_of::<GpuLoads<f32>>(), 48);
        assert_eq!(size_of::<GpuLoads<f64>>(), 80);
        assert_eq!(offset_of!(GpuLoads<f64>, sum_fy_l), 56);
        assert_eq!(offset_of!(GpuLoads<f64>, loaded_r), 64);
        assert_eq!(offset_of!(GpuLoads<f32>, unloaded_l), 44);
        let names = [
            "peak_f2_r",
            "peak_f2_l",
            "peak_q_r",
            "peak_q_l",
            "sum_fx_r",
            "sum_fx_l",
            "sum_fy_r",
            "sum_fy_l",
            "loaded_r",
            "loaded_l",
            "unloaded_r",
            "unloaded_l",
        ];
        for (src, e) in [
            (shader_source::<f32>(8), 4u32),
            (shader_source::<f64>(8), 8),
        ] {
            let (m, span) = wgsl_layout(&src, "Loads");
            assert_eq!(span, 8 * e + 16);
            assert_eq!(m.iter().map(|x| x.0.as_str()).collect::<Vec<_>>(), names);
            let want: Vec<u32> = (0..12)
                .map(|i| if i < 8 { i * e } else { 8 * e + 4 * (i - 8) })
                .collect();
            assert_eq!(m.iter().map(|x| x.1).collect::<Vec<_>>(), want);
        }
    }

    #[test]
    fn kernels_validate_and_call_no_transcendental_function() {
        for src in [shader_source::<f32>(8), shader_source::<f64>(8)] {
            let module = wgpu::naga::front::wgsl::parse_str(&src).unwrap();
            let mut v = wgpu::naga::valid::Validator::new(
                wgpu::naga::valid::ValidationFlags::all(),
                wgpu::naga::valid::Capabilities::FLOAT64,
            );
            v.validate(&module).expect("kernel validates");
            for f in ["sin(", "cos(", "exp(", "log(", "pow(", "tan("] {
                let body = &src[src.find("struct Control").unwrap()..];
                assert!(!body.contains(f), "kernel calls {f}");
            }
        }
    }

    #[test]
    fn the_kernels_workgroup_size_is_the_hosts() {
        for src in [shader_source::<f32>(8), shader_source::<f64>(8)] {
            let module = wgpu::naga::front::wgsl::parse_str(&src).unwrap();
            let ep = module
                .entry_points
                .iter()
                .find(|e| e.name == "main")
                .expect("main");
            assert_eq!(ep.workgroup_size, [WORKGROUP, 1, 1]);
            assert!(
                !src[src.find("struct Control").unwrap()..].contains("64u"),
                "no literal workgroup size left in the kernel"
            );
        }
    }

    #[test]
    fn prelude_literals_round_trip_exactly() {
        for v in RK4_A.iter().chain(&RK4_B) {
            assert_eq!(f32::literal(*v).parse::<f32>().unwrap(), *v as f32);
            assert_eq!(f64::literal(*v).parse::<f64>().unwrap(), *v);
        }
    }
}
