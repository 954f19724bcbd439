//! Picks the SMLAD dot-product path (`kernels::linear::dsp`) for cores with the DSP extension.
//! Stable rustc does not expose ARM's `target_feature = "dsp"` to `cfg`, so this decides from
//! the target and the CPU named in the rustflags: `cfg(cisense_dsp)` on thumbv7em (Cortex-M4,
//! M7) and on thumbv8m.main built for an M33/M35P (`-C target-cpu=cortex-m33|cortex-m35p`, or
//! `-C target-feature=+dsp`). Not for the M55/M85: there LLVM vectorises the portable loop
//! with Helium (MVE), which beats SMLAD (README, footprint table). `CISENSE_NO_DSP=1` forces
//! the portable kernels everywhere.
//!
//! `cfg(cisense_soft_f64)`: bare-metal cores without a double-precision FPU (every embedded
//! target but the M55/M85 built for their CPU), where `f64` arithmetic is a software library
//! call. The message's detection conversions then take their integer formulations
//! (`message.rs`: the same bits, tested exhaustively against the `f64` ones).
use std::env;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(cisense_dsp)");
    println!("cargo::rustc-check-cfg=cfg(cisense_soft_f64)");
    println!("cargo:rerun-if-env-changed=CISENSE_NO_DSP");
    let target = env::var("TARGET").unwrap_or_default();
    let flags = env::var("CARGO_ENCODED_RUSTFLAGS").unwrap_or_default();
    let dsp_cpu = ["cortex-m33", "cortex-m35p"]
        .iter()
        .any(|c| flags.contains(&format!("target-cpu={c}")))
        || (flags.contains("+dsp")
            && !flags.contains("cortex-m55")
            && !flags.contains("cortex-m85"));
    let off = env::var("CISENSE_NO_DSP").is_ok_and(|v| !v.is_empty() && v != "0");
    if !off && (target.starts_with("thumbv7em") || (target.starts_with("thumbv8m.main") && dsp_cpu))
    {
        println!("cargo:rustc-cfg=cisense_dsp");
    }
    let bare = env::var("CARGO_CFG_TARGET_OS").is_ok_and(|os| os == "none");
    let hard_f64 = ["cortex-m55", "cortex-m85"]
        .iter()
        .any(|c| flags.contains(&format!("target-cpu={c}")));
    if bare && !hard_f64 {
        println!("cargo:rustc-cfg=cisense_soft_f64");
    }
}
