#!/usr/bin/env bash
# Builds the Modelica Reference FMUs (https://github.com/modelica/Reference-FMUs) from a clone you
# give, for FMI 2.0 and FMI 3.0, into target/fmu/reference/, and compares the orchestrator with fmpy
# on each (tests/fmus/compare_with_fmpy.py). Nothing of theirs is in this repository, and CI does not
# run this: it needs the clone, gcc and zip.
#
#     git clone https://github.com/modelica/Reference-FMUs ~/Reference-FMUs
#     scripts/reference-fmus.sh ~/Reference-FMUs
set -euo pipefail
src="$(cd "${1:?usage: scripts/reference-fmus.sh REFERENCE_FMUS_CLONE}" && pwd)"
cd "$(dirname "$0")/.."
root="$(pwd)"
out="$root/target/fmu/reference"
rm -rf "$out" && mkdir -p "$out"
cargo build --release -q -p orchestrator
for version in 2 3; do
    platform=$([ "$version" = 2 ] && echo linux64 || echo x86_64-linux)
    for model in BouncingBall Dahlquist Feedthrough Resource Stair StateSpace VanDerPol; do
        [ -f "$src/$model/FMI$version.xml" ] || continue
        dir="$out/build/$model$version"
        mkdir -p "$dir/binaries/$platform"
        cp "$src/$model/FMI$version.xml" "$dir/modelDescription.xml"
        if [ -f "$src/$model/y.txt" ]; then mkdir -p "$dir/resources" && cp "$src/$model/y.txt" "$dir/resources/"; fi
        gcc -shared -fPIC -O2 -DFMI_VERSION="$version" -DDISABLE_PREFIX -I"$src/include" -I"$src/$model" \
            "$src/$model/model.c" "$src/src/fmi${version}Functions.c" "$src/src/cosimulation.c" \
            -o "$dir/binaries/$platform/$model.so" -lm
        (cd "$dir" && zip -q -r "$out/${model}_fmi$version.fmu" .)
    done
done
rm -rf "$out/build"
.venv/bin/python tests/fmus/compare_with_fmpy.py "$out"/*.fmu
