//! Build script shared by every package that links libtorch: it embeds the torch `lib` folder
//! (reported by torch-sys as `DEP_TCH_LIBTORCH_LIB`) as an rpath, so that binaries and test
//! executables run without the user setting `LD_LIBRARY_PATH`.

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    match std::env::var("DEP_TCH_LIBTORCH_LIB") {
        Ok(dir) => println!("cargo:rustc-link-arg=-Wl,-rpath,{dir}"),
        Err(_) => println!("cargo:warning=torch-sys did not report its lib folder; set LD_LIBRARY_PATH to run"),
    }
}
