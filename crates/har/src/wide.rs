//! The hot numeric loops compiled for the machine's widest vectors (AVX2 where the CPU has it),
//! chosen at run time. The release build targets baseline x86-64 (SSE2, two `f64` a register)
//! so that one binary runs on any x86-64 host; a loop run through [`wide`] is also compiled for
//! x86-64-v3 (four a register) and that copy is taken when the CPU has it. Only the vector width
//! changes: no loop here fuses a multiply and an add (Rust never contracts `a * b + c` into one
//! rounding), so every sum keeps the bits it has without it.

pub use pulp::{Simd, WithSimd};

/// Runs `op` compiled with the widest instruction set the CPU offers (pulp's dispatch, which
/// detects it once). Its `with_simd` and what that calls are compiled so only where they are
/// `#[inline(always)]` (a closure would be a function of its own, compiled for the baseline).
#[inline(always)]
pub fn wide<Op: WithSimd>(op: Op) -> Op::Output {
    pulp::Arch::new().dispatch(op)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sum_run_wide_has_the_bits_it_has_without() {
        // sixteen chains side by side, as the posture net's forward pass adds them
        let x: Vec<f64> = (0..73).map(|i| (i as f64 * 0.37).sin()).collect();
        let w: Vec<f64> = (0..73 * 16).map(|i| (i as f64 * 0.11).cos()).collect();
        #[inline(always)]
        fn chains(x: &[f64], w: &[f64]) -> [f64; 16] {
            let mut acc = [-0.0_f64; 16];
            for (v, ws) in x.iter().zip(w.chunks_exact(16)) {
                for l in 0..16 {
                    acc[l] += ws[l] * v;
                }
            }
            acc
        }
        struct Chains<'a>(&'a [f64], &'a [f64]);
        impl WithSimd for Chains<'_> {
            type Output = [f64; 16];
            #[inline(always)]
            fn with_simd<S: Simd>(self, _: S) -> [f64; 16] {
                chains(self.0, self.1)
            }
        }
        let narrow = chains(&x, &w);
        let wide_sums = wide(Chains(&x, &w));
        for l in 0..16 {
            let one_chain: f64 = x.iter().enumerate().map(|(i, v)| w[i * 16 + l] * v).sum();
            assert_eq!(narrow[l].to_bits(), one_chain.to_bits());
            assert_eq!(wide_sums[l].to_bits(), one_chain.to_bits());
        }
    }
}
