//! Build checks that turn obscure link failures into a clear message.

fn main() {
    println!("cargo:rerun-if-env-changed=APRILTAG_SYS_METHOD");
    // apriltag-sys must build the AprilTag 3.4.5 sources it bundles; the
    // project's .cargo/config.toml sets this. Without it, a system
    // libapriltag (Debian ships 3.3) is linked and `image_u8_*` is missing.
    match std::env::var("APRILTAG_SYS_METHOD").as_deref() {
        Ok("raw,static") => {}
        other => println!(
            "cargo:warning=APRILTAG_SYS_METHOD is {other:?}, expected \"raw,static\" (set in .cargo/config.toml); \
             apriltag-sys may link an older system libapriltag and fail"
        ),
    }
}
