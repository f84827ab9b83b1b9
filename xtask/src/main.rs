//! Build tasks. `cargo xtask fmu` builds the plant and controller libraries in release mode and
//! packages `target/fmu/vsj_space_manipulator.fmu` and `target/fmu/vsj_controller.fmu`;
//! `cargo xtask test-fmus` builds and packages the test FMUs of `tests/fmus` (other models than our
//! plant, FMI 2.0 and 3.0) as `target/fmu/tests/*.fmu`; `cargo xtask ssp` writes `ssp/vsj_system.ssp`
//! (SSP 1.0: both FMUs connected, the paper scenario's parameters) from the FMUs `fmu` packaged.
#![deny(missing_docs)]

mod ssp;

use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

const MODEL_IDENTIFIER: &str = "vsj_space_manipulator";
const CONTROLLER_IDENTIFIER: &str = "vsj_controller";

/// The workspace this xtask runs for. `cargo run` sets `CARGO_MANIFEST_DIR` at run time; the
/// compile-time value is only the fallback, because a target directory shared by two checkouts
/// may hold an xtask built from the other one.
fn workspace_root() -> PathBuf {
    let manifest_dir = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    manifest_dir
        .parent()
        .expect("xtask sits in the workspace")
        .to_path_buf()
}

fn target_dir(root: &Path) -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| root.join("target"))
}

/// Builds the cdylibs of `packages` in release mode.
fn build_libraries(root: &Path, packages: &[String]) -> Result<()> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut command = Command::new(cargo);
    command
        .current_dir(root)
        .args(["build", "--release", "--lib"]);
    for p in packages {
        command.args(["--package", p]);
    }
    let status = command.status().context("running cargo build")?;
    if !status.success() {
        bail!("cargo build of {} failed", packages.join(", "));
    }
    Ok(())
}

/// The built `lib<name>.so`.
fn library(root: &Path, name: &str) -> Result<PathBuf> {
    let lib = target_dir(root)
        .join("release")
        .join(format!("lib{name}.so"));
    if !lib.exists() {
        bail!("expected the built library at {}", lib.display());
    }
    Ok(lib)
}

/// Zips `entries` (archive name, bytes) into `fmu`, through a temporary file so that a failed
/// run never leaves a half-written FMU behind.
fn package(fmu: &Path, entries: &[(String, Vec<u8>)]) -> Result<()> {
    let out_dir = fmu.parent().context("an FMU path has a folder")?;
    std::fs::create_dir_all(out_dir)?;
    let mut tmp = fmu.as_os_str().to_owned();
    tmp.push(".partial");
    let tmp = PathBuf::from(tmp);
    let file =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    for (name, bytes) in entries {
        zip.start_file(name.as_str(), options)?;
        zip.write_all(bytes)?;
    }
    zip.finish()?;
    std::fs::rename(&tmp, fmu)?;
    Ok(())
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("reading {}", path.display()))
}

/// The plant FMU and the controller FMU, built together.
fn fmus(root: &Path) -> Result<Vec<PathBuf>> {
    build_libraries(
        root,
        &["plant-fmu".to_string(), "controller-fmu".to_string()],
    )?;
    Ok(vec![plant_fmu(root)?, controller_fmu(root)?])
}

/// The controller FMU: its modelDescription.xml is the one `controller-fmu`'s test holds equal
/// to what `fmu-kit` writes from its variable table.
fn controller_fmu(root: &Path) -> Result<PathBuf> {
    let lib = library(root, CONTROLLER_IDENTIFIER)?;
    let fmu = root
        .join("target")
        .join("fmu")
        .join(format!("{CONTROLLER_IDENTIFIER}.fmu"));
    package(
        &fmu,
        &[
            (
                "modelDescription.xml".to_string(),
                read(&root.join("controller-fmu/modelDescription.xml"))?,
            ),
            (
                format!("binaries/linux64/{CONTROLLER_IDENTIFIER}.so"),
                read(&lib)?,
            ),
            (
                "documentation/index.html".to_string(),
                read(&root.join("controller-fmu/documentation/index.html"))?,
            ),
        ],
    )?;
    Ok(fmu)
}

fn plant_fmu(root: &Path) -> Result<PathBuf> {
    let lib = library(root, MODEL_IDENTIFIER)?;
    let fmu = root
        .join("target")
        .join("fmu")
        .join(format!("{MODEL_IDENTIFIER}.fmu"));
    package(
        &fmu,
        &[
            (
                "modelDescription.xml".to_string(),
                read(&root.join("modelDescription/modelDescription.xml"))?,
            ),
            (
                format!("binaries/linux64/{MODEL_IDENTIFIER}.so"),
                read(&lib)?,
            ),
            (
                "documentation/index.html".to_string(),
                read(&root.join("plant-fmu/documentation/index.html"))?,
            ),
        ],
    )?;
    Ok(fmu)
}

/// The test FMUs: each model of `test_fmu_models::CATALOG` is built by the cdylib package
/// `fmu-<identifier with dashes>` and packaged with the modelDescription.xml written from its
/// table, its binary in the platform folder of its FMI version.
fn test_fmus(root: &Path) -> Result<Vec<PathBuf>> {
    use test_fmu_models::{FmiVersion, CATALOG};
    let packages: Vec<String> = CATALOG
        .iter()
        .map(|m| format!("fmu-{}", m.info.identifier.replace('_', "-")))
        .collect();
    build_libraries(root, &packages)?;
    let mut written = vec![];
    for model in CATALOG {
        let id = model.info.identifier;
        let platform = match model.info.version {
            FmiVersion::V2 => "linux64",
            FmiVersion::V3 => "x86_64-linux",
        };
        let fmu = root
            .join("target")
            .join("fmu")
            .join("tests")
            .join(format!("{id}.fmu"));
        package(
            &fmu,
            &[
                (
                    "modelDescription.xml".to_string(),
                    (model.model_description)().into_bytes(),
                ),
                (
                    format!("binaries/{platform}/{id}.so"),
                    read(&library(root, id)?)?,
                ),
            ],
        )?;
        written.push(fmu);
    }
    Ok(written)
}

fn main() -> Result<()> {
    let task = std::env::args().nth(1).unwrap_or_default();
    match task.as_str() {
        "fmu" => {
            for fmu in fmus(&workspace_root())? {
                println!("{}", fmu.display());
            }
            Ok(())
        }
        "ssp" => {
            println!("{}", ssp::archive(&workspace_root())?.display());
            Ok(())
        }
        "test-fmus" => {
            for fmu in test_fmus(&workspace_root())? {
                println!("{}", fmu.display());
            }
            Ok(())
        }
        _ => bail!("usage: cargo xtask fmu | cargo xtask ssp | cargo xtask test-fmus"),
    }
}
