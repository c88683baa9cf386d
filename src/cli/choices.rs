//! The command line's choice lists: clap's `ValueEnum` types, each mapped to the library enum it
//! selects, so that clap stays in this layer (tests/layers.rs checks it).

use crate::commands::orbit::SpectrumBackend;
use crate::commands::spec::Continuation;
use crate::engine::backend::{BackendChoice, Method};
use crate::engine::gpu::device::GpuApi;
use crate::integrate::ensemble::Precision;
use crate::report::columnar::Format;

/// Defines a clap choice list and its mapping onto the library enum of the same variants.
macro_rules! choice {
    ($(#[$doc:meta])* $arg:ident => $lib:ident { $($(#[$vdoc:meta])* $v:ident),+ $(,)? }) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
        pub enum $arg {
            $($(#[$vdoc])* $v),+
        }

        impl From<$arg> for $lib {
            fn from(a: $arg) -> $lib {
                match a {
                    $($arg::$v => $lib::$v),+
                }
            }
        }
    };
}

choice! {
    /// `--method`.
    MethodArg => Method {
        /// Fixed-step classical RK4, integer steps per revolution.
        Rk4,
        /// DOP853 with error control (f64 only): the reference.
        Adaptive,
    }
}

choice! {
    /// `--precision`.
    PrecisionArg => Precision { F64, F32 }
}

choice! {
    /// `--backend`.
    BackendArg => BackendChoice {
        /// A GPU adapter if one exists, else the CPU.
        Auto,
        Cpu,
        Gpu,
    }
}

choice! {
    /// `--gpu-backend`.
    GpuApiArg => GpuApi {
        /// Every API this platform offers (or those wgpu's WGPU_BACKEND variable names), the
        /// best adapter first.
        Auto,
        /// Vulkan (Linux, Windows, Android; lavapipe without a GPU).
        Vulkan,
        /// Metal (macOS, iOS): no f64.
        Metal,
        /// Direct3D 12 (Windows).
        Dx12,
        /// OpenGL / OpenGL ES (compute shaders, GL 4.3 or ES 3.1): no f64.
        Gl,
    }
}

choice! {
    /// `--format`.
    FormatArg => Format {
        /// CSV, or Parquet when the samples would take more than 1 GiB as CSV.
        Auto,
        Csv,
        Parquet,
    }
}

choice! {
    /// `orbit --spectrum-backend`.
    SpectrumBackendArg => SpectrumBackend {
        /// f64 RK4 with a Householder QR each revolution (nalgebra): the reference.
        Cpu,
        /// The GPU kernel's spectrum mode (modified Gram-Schmidt), f64 where the adapter has
        /// SHADER_F64, else f32.
        Gpu,
    }
}

choice! {
    /// `--continuation`.
    ContinuationArg => Continuation { Up, Down, Both }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ValueEnum;

    /// Each choice selects the library variant of its own name: the command line's spelling
    /// (`rk4`, `f32`, `parquet`) is the lower-cased variant, as run.json writes it.
    fn same_names<A: ValueEnum + Copy + Into<L>, L: std::fmt::Debug>() {
        for a in A::value_variants() {
            let name = a.to_possible_value().unwrap().get_name().to_string();
            let lib = format!("{:?}", (*a).into()).to_lowercase();
            assert_eq!(name, lib);
        }
    }

    #[test]
    fn every_choice_maps_to_the_variant_of_its_name() {
        same_names::<MethodArg, Method>();
        same_names::<PrecisionArg, Precision>();
        same_names::<BackendArg, BackendChoice>();
        same_names::<GpuApiArg, GpuApi>();
        same_names::<FormatArg, Format>();
        same_names::<ContinuationArg, Continuation>();
        same_names::<SpectrumBackendArg, SpectrumBackend>();
    }
}
