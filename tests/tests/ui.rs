//! Compile errors of `ocp!`: each case in `tests/ui/<topic>/` with the
//! messages it must produce, at the spans they must point to.

#[test]
fn compile_errors() {
    let t = trybuild::TestCases::new();
    t.compile_fail("ui/*/*.rs");
}
