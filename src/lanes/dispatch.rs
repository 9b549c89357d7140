//! The run-time choice of build for the lane loops: the same code compiled for the
//! baseline target and for AVX2, picked by what the CPU has.

/// Which build of a lane pass runs (the engine's per-pack pass, the batched arm IK).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// The baseline target's vector width (SSE2 on x86-64).
    Baseline,
    /// AVX2, when the CPU has it (detected at run time).
    Avx2,
}

impl Kernel {
    /// The widest kernel this CPU runs.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Kernel::Avx2;
        }
        Kernel::Baseline
    }

    /// The kernel's name in reports and instruction baselines: `avx2`, and the baseline
    /// by its instruction set (`sse2` on x86-64).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx2 => "avx2",
            Kernel::Baseline if cfg!(target_arch = "x86_64") => "sse2",
            Kernel::Baseline => "baseline",
        }
    }

    /// `self` if this CPU runs it, else [`Kernel::Baseline`].
    pub fn or_baseline(self) -> Kernel {
        if self == Kernel::detect() {
            self
        } else {
            Kernel::Baseline
        }
    }
}
