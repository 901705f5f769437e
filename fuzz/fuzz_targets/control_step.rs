//! Lift, sphere homography, decomposition and each control law on
//! arbitrary point sets: the bytes give ξ, f and, for each board point of
//! the desired and the current view, whether it is seen and its pixel
//! (`vsphere::testing::control_step_input`).
//! Oracle (`vsphere::testing::check_control_step`): no panic, and every
//! step that succeeds is finite throughout.

#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Err(failure) = vsphere::testing::check_control_step(data) {
        panic!("{failure}");
    }
});
