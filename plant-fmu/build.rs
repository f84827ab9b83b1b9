// Export only the FMI functions from the shared library (dependencies may define C symbols).
fn main() {
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    let script = out.join("exports.map");
    std::fs::write(&script, "{\n  global: fmi2*;\n  local: *;\n};\n")
        .expect("write version script");
    println!(
        "cargo:rustc-cdylib-link-arg=-Wl,--version-script={}",
        script.display()
    );
    println!("cargo:rerun-if-changed=build.rs");
}
