#!/usr/bin/env bash
# The light tier of the mutation campaign (benches/NOTES.md, "Mutation
# campaign"): ocp-runtime's and ocp-macros' unit tests and the ocp-tests
# files that need no generated-examples model, built as a package of their
# own, so that a mutant rebuilds neither generated-examples nor the tests
# that use it (3-10 s a mutant against 1-4 min).
#
#   benches/mutants_light.sh CLONE [cargo-mutants options]
#   benches/mutants_light.sh ../mut -f ocp-runtime/src/rti/merit.rs -o /tmp/merit
#
# CLONE is a clone or worktree kept for the campaign: the script adds the
# package `tests/light` to its workspace (uncommitted) and runs
# `cargo mutants --in-place` there. cargo-mutants 27 from crates.io.
set -euo pipefail
clone=$1
shift
cd "$clone"
mkdir -p tests/light
{
    printf '[package]\nname = "ocp-light"\nedition.workspace = true\nversion.workspace = true\npublish = false\n\n'
    printf '[dependencies]\nocp-macros.workspace = true\nocp-runtime.workspace = true\n\n'
    printf '[dev-dependencies]\nrand.workspace = true\nnalgebra = { workspace = true, features = ["std"] }\n'
    # ui.rs needs trybuild and its own build; no_std.rs the no-std binary.
    for f in $(grep -L generated_examples tests/tests/*.rs); do
        name=$(basename "$f" .rs)
        case $name in ui | no_std) continue ;; esac
        printf '\n[[test]]\nname = "%s"\npath = "../tests/%s.rs"\n' "$name" "$name"
    done
} > tests/light/Cargo.toml
grep -q '"tests/light"' Cargo.toml || sed -i 's|^members = \[\(.*\)\]|members = [\1, "tests/light"]|' Cargo.toml
exec cargo mutants --in-place --baseline skip -t 300 "$@" \
    --test-package ocp-macros --test-package ocp-runtime --test-package ocp-light -- --tests
