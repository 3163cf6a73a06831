//! Prints every path per receiver for a UAV at one point, as `skysense paths` will.
//!
//! `cargo run --release -p skysense-sim --example paths -- SCENE X Y Z [VX VY VZ]`

use skysense_sim::{Scene, Simulator, TargetState, Vec3};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: paths SCENE X Y Z [VX VY VZ]";
    let scene = Scene::from_file(args.first().ok_or(usage)?)?;
    let numbers: Vec<f64> = args[1..].iter().map(|a| a.parse()).collect::<Result<_, _>>()?;
    let (position, velocity) = match numbers.as_slice() {
        [x, y, z] => (Vec3::new(*x, *y, *z), Vec3::ZERO),
        [x, y, z, vx, vy, vz] => (Vec3::new(*x, *y, *z), Vec3::new(*vx, *vy, *vz)),
        _ => return Err(usage.into()),
    };
    print!("{}", Simulator::new(&scene).report(&TargetState { position, velocity }));
    Ok(())
}
