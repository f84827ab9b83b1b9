//! Build tasks. `cargo xtask fmu` builds the plant library in release mode and packages
//! `target/fmu/vsj_space_manipulator.fmu`.

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const MODEL_IDENTIFIER: &str = "vsj_space_manipulator";

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
}

fn build_library(root: &Path) -> Result<PathBuf> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(root)
        .args(["build", "--release", "--package", "plant-fmu", "--lib"])
        .status()
        .context("running cargo build")?;
    if !status.success() {
        bail!("cargo build of plant-fmu failed");
    }
    let lib = target_dir(root)
        .join("release")
        .join(format!("lib{MODEL_IDENTIFIER}.so"));
    if !lib.exists() {
        bail!("expected the built library at {}", lib.display());
    }
    Ok(lib)
}

fn package(root: &Path, lib: &Path) -> Result<PathBuf> {
    let out_dir = root.join("target").join("fmu");
    std::fs::create_dir_all(&out_dir)?;
    let fmu = out_dir.join(format!("{MODEL_IDENTIFIER}.fmu"));
    let tmp = out_dir.join(format!("{MODEL_IDENTIFIER}.fmu.partial"));
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    let entries = [
        (
            "modelDescription.xml".to_string(),
            root.join("modelDescription/modelDescription.xml"),
        ),
        (
            format!("binaries/linux64/{MODEL_IDENTIFIER}.so"),
            lib.to_path_buf(),
        ),
        (
            "documentation/index.html".to_string(),
            root.join("plant-fmu/documentation/index.html"),
        ),
    ];
    for (name, source) in entries {
        let bytes =
            std::fs::read(&source).with_context(|| format!("reading {}", source.display()))?;
        zip.start_file(name, options)?;
        zip.write_all(&bytes)?;
    }
    zip.finish()?;
    std::fs::rename(&tmp, &fmu)?;
    Ok(fmu)
}

fn main() -> Result<()> {
    let task = std::env::args().nth(1).unwrap_or_default();
    match task.as_str() {
        "fmu" => {
            let root = workspace_root();
            let lib = build_library(&root)?;
            let fmu = package(&root, &lib)?;
            println!("{}", fmu.display());
            Ok(())
        }
        _ => bail!("usage: cargo xtask fmu"),
    }
}
