//! Sine, cosine, tangent, arcsine and atan2 over lanes of eight values, for
//! work done on millions of readings at once (laser-target poses).
//!
//! Where the machine has them, the kernels are glibc's vector math library
//! (libmvec: its AVX-512 or AVX2 functions, within 4 ulp), found when first
//! asked for: metronet is built once for every x86-64 CPU, so the choice is
//! made at run time, by the CPU's features and by whether this glibc (2.35 or
//! later) has the functions. Elsewhere, and as the reference the vector
//! kernels are tested against, std's scalar functions. Loading the platform's
//! math library is the only thing done outside the process here; no data is
//! read. Setting the environment variable `METRONET_TRIG=std` forces std's
//! functions (the path every platform without libmvec takes); building
//! without the default feature `libmvec` leaves libmvec out altogether.
//!
//! This crate holds the project's `unsafe` code (loading libmvec, calling
//! its vector ABI, running work with wider instructions enabled), so that
//! metronet-core can forbid it.

use std::sync::OnceLock;

/// How many values each function takes at once.
pub const LANES: usize = 8;

/// Eight values.
pub type Lanes = [f64; LANES];

type Unary = Box<dyn Fn(&Lanes) -> Lanes + Send + Sync>;
type Binary = Box<dyn Fn(&Lanes, &Lanes) -> Lanes + Send + Sync>;

/// The instructions a set of kernels needs beyond the baseline (AVX2 and
/// AVX-512 kernels exist only where libmvec does).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(dead_code)]
enum Isa {
    Baseline,
    Avx2,
    Avx512,
}

/// A set of trigonometric kernels over [`Lanes`].
pub struct Trig {
    name: &'static str,
    isa: Isa,
    sin: Unary,
    cos: Unary,
    tan: Unary,
    asin: Unary,
    atan2: Binary,
}

impl Trig {
    /// Every set of kernels this machine has, fastest first, std's last
    /// (found once).
    pub fn all() -> &'static [Trig] {
        static ALL: OnceLock<Vec<Trig>> = OnceLock::new();
        ALL.get_or_init(|| {
            let forced_std = std::env::var("METRONET_TRIG").is_ok_and(|v| v == "std");
            let mut all = if forced_std {
                Vec::new()
            } else {
                libmvec::load()
            };
            all.push(Trig::scalar());
            all
        })
    }

    /// The fastest kernels this machine has.
    pub fn fastest() -> &'static Trig {
        &Trig::all()[0]
    }

    /// std's scalar functions, lane by lane.
    pub fn std() -> &'static Trig {
        Trig::all().last().expect("std's kernels are always there")
    }

    fn scalar() -> Trig {
        Trig {
            name: "std (scalar)",
            isa: Isa::Baseline,
            sin: Box::new(|x| x.map(f64::sin)),
            cos: Box::new(|x| x.map(f64::cos)),
            tan: Box::new(|x| x.map(f64::tan)),
            asin: Box::new(|x| x.map(f64::asin)),
            atan2: Box::new(|y, x| std::array::from_fn(|k| y[k].atan2(x[k]))),
        }
    }

    /// Which kernels these are, e.g. "libmvec AVX-512".
    pub fn name(&self) -> &'static str {
        self.name
    }

    /// Runs `work` compiled with the instructions these kernels need
    /// enabled, so that the arithmetic between the kernels is vectorised as
    /// wide as they are. Only code inlined into `work` (`#[inline(always)]`)
    /// is compiled so. The instructions change how many values one holds, not
    /// the result: without fast-math, a * b + c is never fused.
    pub fn widened<R>(&self, work: impl FnOnce() -> R) -> R {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2")]
            unsafe fn avx2<R>(work: impl FnOnce() -> R) -> R {
                work()
            }
            #[target_feature(enable = "avx512f")]
            unsafe fn avx512<R>(work: impl FnOnce() -> R) -> R {
                work()
            }
            // SAFETY: kernels of an ISA exist only where the CPU has it
            // (`libmvec::load` checks).
            match self.isa {
                Isa::Avx512 => unsafe { avx512(work) },
                Isa::Avx2 => unsafe { avx2(work) },
                Isa::Baseline => work(),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            debug_assert_eq!(self.isa, Isa::Baseline);
            work()
        }
    }

    pub fn sin(&self, x: &Lanes) -> Lanes {
        (self.sin)(x)
    }

    pub fn cos(&self, x: &Lanes) -> Lanes {
        (self.cos)(x)
    }

    pub fn tan(&self, x: &Lanes) -> Lanes {
        (self.tan)(x)
    }

    pub fn asin(&self, x: &Lanes) -> Lanes {
        (self.asin)(x)
    }

    /// atan2(y, x), lane by lane.
    pub fn atan2(&self, y: &Lanes, x: &Lanes) -> Lanes {
        (self.atan2)(y, x)
    }
}

#[cfg(all(
    feature = "libmvec",
    target_arch = "x86_64",
    target_os = "linux",
    target_env = "gnu"
))]
mod libmvec {
    //! The x86-64 vector function ABI: `_ZGVeN8v_sin` takes and returns eight
    //! doubles in a zmm register (AVX-512), `_ZGVdN4v_sin` four in a ymm
    //! register (AVX2); `vv` marks two vector arguments. Rust's `__m512d` and
    //! `__m256d` are passed in those registers by functions compiled with the
    //! matching target feature, which is why every call goes through one.
    #![allow(improper_ctypes_definitions)]

    use super::{Isa, Lanes, Trig, LANES};
    use std::arch::x86_64::*;
    use std::sync::Arc;

    type Unary512 = unsafe extern "C" fn(__m512d) -> __m512d;
    type Binary512 = unsafe extern "C" fn(__m512d, __m512d) -> __m512d;
    type Unary256 = unsafe extern "C" fn(__m256d) -> __m256d;
    type Binary256 = unsafe extern "C" fn(__m256d, __m256d) -> __m256d;

    #[target_feature(enable = "avx512f")]
    unsafe fn unary512(f: Unary512, x: &Lanes) -> Lanes {
        let mut y = [0.0; LANES];
        _mm512_storeu_pd(y.as_mut_ptr(), f(_mm512_loadu_pd(x.as_ptr())));
        y
    }

    #[target_feature(enable = "avx512f")]
    unsafe fn binary512(f: Binary512, a: &Lanes, b: &Lanes) -> Lanes {
        let mut y = [0.0; LANES];
        let (a, b) = (_mm512_loadu_pd(a.as_ptr()), _mm512_loadu_pd(b.as_ptr()));
        _mm512_storeu_pd(y.as_mut_ptr(), f(a, b));
        y
    }

    #[target_feature(enable = "avx2")]
    unsafe fn unary256(f: Unary256, x: &Lanes) -> Lanes {
        let mut y = [0.0; LANES];
        for h in [0, 4] {
            let v = f(_mm256_loadu_pd(x.as_ptr().add(h)));
            _mm256_storeu_pd(y.as_mut_ptr().add(h), v);
        }
        y
    }

    #[target_feature(enable = "avx2")]
    unsafe fn binary256(f: Binary256, a: &Lanes, b: &Lanes) -> Lanes {
        let mut y = [0.0; LANES];
        for h in [0, 4] {
            let v = f(
                _mm256_loadu_pd(a.as_ptr().add(h)),
                _mm256_loadu_pd(b.as_ptr().add(h)),
            );
            _mm256_storeu_pd(y.as_mut_ptr().add(h), v);
        }
        y
    }

    /// libmvec's kernels for each register width this CPU has, widest first;
    /// none without the CPU features, libmvec, or these functions in it.
    pub(super) fn load() -> Vec<Trig> {
        // SAFETY: libmvec is glibc's own; loading it runs no initialisers of
        // consequence. The library is kept alive by every kernel that uses it.
        let Ok(lib) = (unsafe { libloading::Library::new("libmvec.so.1") }) else {
            return Vec::new();
        };
        let lib = Arc::new(lib);
        let symbol = |name: &str| -> Option<*const ()> {
            // SAFETY: the address is only called through the type its
            // mangled name declares (vector length and argument count).
            unsafe { lib.get::<*const ()>(name.as_bytes()).ok().map(|s| *s) }
        };
        // The kernels of one width: `$prefix` names the width in libmvec's
        // mangling, `$unary` and `$binary` are the functions that call them
        // with that target feature enabled.
        macro_rules! kernels {
            ($label:literal, $isa:expr, $prefix:literal, $u:ty, $b:ty, $unary:ident, $binary:ident) => {
                (|| {
                    // SAFETY (the transmutes): the CPU has the feature the kernels'
                    // ABI needs (checked by the caller), and each address has the
                    // signature its mangled name states.
                    let unary = |name: &str| -> Option<super::Unary> {
                        let f: $u = unsafe {
                            std::mem::transmute(symbol(&format!("{}v_{name}", $prefix))?)
                        };
                        let keep = lib.clone();
                        Some(Box::new(move |x| {
                            let _ = &keep;
                            unsafe { $unary(f, x) }
                        }))
                    };
                    let f: $b =
                        unsafe { std::mem::transmute(symbol(concat!($prefix, "vv_atan2"))?) };
                    let keep = lib.clone();
                    Some(Trig {
                        name: $label,
                        isa: $isa,
                        sin: unary("sin")?,
                        cos: unary("cos")?,
                        tan: unary("tan")?,
                        asin: unary("asin")?,
                        atan2: Box::new(move |y, x| {
                            let _ = &keep;
                            unsafe { $binary(f, y, x) }
                        }),
                    })
                })()
            };
        }
        let mut found = Vec::new();
        if is_x86_feature_detected!("avx512f") {
            found.extend(kernels!(
                "libmvec AVX-512",
                Isa::Avx512,
                "_ZGVeN8",
                Unary512,
                Binary512,
                unary512,
                binary512
            ));
        }
        if is_x86_feature_detected!("avx2") {
            found.extend(kernels!(
                "libmvec AVX2",
                Isa::Avx2,
                "_ZGVdN4",
                Unary256,
                Binary256,
                unary256,
                binary256
            ));
        }
        found
    }
}

#[cfg(not(all(
    feature = "libmvec",
    target_arch = "x86_64",
    target_os = "linux",
    target_env = "gnu"
)))]
mod libmvec {
    pub(super) fn load() -> Vec<super::Trig> {
        Vec::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every vector kernel this machine has agrees with std's within a few
    /// ulp, over the angles of inclinometers and cameras and well beyond.
    #[test]
    fn the_vector_kernels_equal_std_within_ulps() {
        let std = Trig::std();
        for fast in Trig::all() {
            equal_within_ulps(fast, std);
        }
    }

    fn equal_within_ulps(fast: &Trig, std: &Trig) {
        let mut worst = [0.0f64; 5];
        for i in 0..20_000 {
            let x: Lanes =
                std::array::from_fn(|k| ((i * LANES + k) as f64 * 0.618_034).fract() * 6.0 - 3.0);
            let y: Lanes =
                std::array::from_fn(|k| ((i * LANES + k) as f64 * 0.414_214).fract() * 2.0 - 1.0);
            let rel = |a: Lanes, b: Lanes| {
                (0..LANES)
                    .map(|k| (a[k] - b[k]).abs() / b[k].abs().max(f64::MIN_POSITIVE))
                    .fold(0.0, f64::max)
            };
            for (w, e) in worst.iter_mut().zip([
                rel(fast.sin(&x), std.sin(&x)),
                rel(fast.cos(&x), std.cos(&x)),
                rel(fast.tan(&y), std.tan(&y)),
                rel(fast.asin(&y), std.asin(&y)),
                rel(fast.atan2(&y, &x), std.atan2(&y, &x)),
            ]) {
                *w = w.max(e);
            }
        }
        // libmvec's 4 ulp and std's 1: at most 5 * 2^-52 relative.
        for (name, w) in ["sin", "cos", "tan", "asin", "atan2"].iter().zip(worst) {
            assert!(w <= 5.0 * f64::EPSILON, "{} {name}: {w:e}", fast.name());
        }
        println!(
            "{}: largest relative differences from std {worst:?}",
            fast.name()
        );
    }
}
