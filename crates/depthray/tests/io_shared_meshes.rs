//! Loads every real mesh in `shared/meshes` (beside the repository) and checks its counts against the folder's README.

use std::time::Instant;

use depthray::io::{load, Format};

/// `(file, vertices, triangles)` from `shared/meshes/README.md`; vertices for STL are after
/// welding bit-identical positions, triangles after fan triangulation.
const TABLE: &[(&str, usize, usize)] = &[
    (
        "abc_00000002_1ffb81a71e5b402e966b9341_trimesh_001.stl",
        39_526,
        79_264,
    ),
    ("beetle.obj", 1_148, 2_053),
    ("bun_zipper.ply", 35_947, 69_451),
    ("cgal_armadillo.off", 26_002, 52_000),
    ("cow.obj", 2_903, 5_804),
    ("dragon_vrip.ply.gz", 437_645, 871_414),
    ("fandisk.obj", 6_475, 12_946),
    ("modelnet40_airplane_0001.off", 27_817, 54_303),
    ("rocker-arm.obj", 10_044, 20_088),
    (
        "shapenet_a0d3a490ee1b74762a4947824596dce3.obj",
        1_626,
        9_402,
    ),
    ("shrec07_watertight_001_human.off", 4_706, 9_408),
    ("shrec07_watertight_281_armadillo.off", 25_273, 50_542),
    ("shrec07_watertight_321_mech.off", 14_995, 29_986),
    ("spot_triangulated.obj", 2_930, 5_856),
    ("suzanne.obj", 507, 968),
    ("teapot.obj", 3_644, 6_320),
    ("thingi10k_771610.stl", 208, 413),
    ("thingi10k_96590.stl", 228, 412),
    ("tosca_cat0.off", 27_894, 55_712),
    ("tosca_centaur0.off", 15_768, 31_532),
];

use depthray::test_util::shared_meshes_dir as meshes_dir;

#[test]
fn every_shared_mesh_matches_the_readme() {
    let Some(dir) = meshes_dir() else { return };
    let mut failures = Vec::new();
    for &(name, vertices, triangles) in TABLE {
        let path = dir.join(name);
        let t = Instant::now();
        match load(&path) {
            Ok(l) => {
                let got = (l.mesh.positions().len(), l.mesh.num_triangles());
                println!(
                    "{name}: {} vertices, {} triangles, {} polygons triangulated, {} faces dropped, {:.1} ms",
                    got.0,
                    got.1,
                    l.report.polygons_triangulated,
                    l.report.faces_dropped,
                    t.elapsed().as_secs_f64() * 1e3
                );
                if got != (vertices, triangles) {
                    failures.push(format!(
                        "{name}: got {got:?}, README says {:?}",
                        (vertices, triangles)
                    ));
                }
            }
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    // Files in the folder that the table does not know about must still load.
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if TABLE.iter().all(|(n, _, _)| *n != name) && Format::from_path(&path).is_ok() {
            if let Err(e) = load(&path) {
                failures.push(format!("{name} (not in the table): {e}"));
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn suzanne_quads_are_fan_triangulated() {
    let Some(dir) = meshes_dir() else { return };
    let l = load(&dir.join("suzanne.obj")).unwrap();
    // 468 quads + 32 triangles.
    assert_eq!(l.report.polygons_triangulated, 468);
    assert_eq!(l.mesh.num_triangles(), 468 * 2 + 32);
}

#[test]
fn dragon_loads() {
    let Some(dir) = meshes_dir() else { return };
    let t = Instant::now();
    let l = load(&dir.join("dragon_vrip.ply.gz")).unwrap();
    let secs = t.elapsed().as_secs_f64();
    assert!(l.report.gzipped);
    assert_eq!(l.report.format, Some(Format::Ply));
    assert_eq!(l.mesh.num_triangles(), 871_414);
    assert_eq!(l.mesh.positions().len(), 437_645);
    let info = l.mesh.info();
    assert_eq!(info.boundary_edges, 4_270);
    assert_eq!(info.degenerate_triangles, 108);
    println!("dragon_vrip.ply.gz loaded in {:.3} s (not asserted)", secs);
}

#[test]
fn watertight_meshes_are_watertight() {
    let Some(dir) = meshes_dir() else { return };
    for name in [
        "cgal_armadillo.off",
        "cow.obj",
        "shrec07_watertight_001_human.off",
        "tosca_centaur0.off",
    ] {
        assert!(
            load(&dir.join(name)).unwrap().mesh.info().watertight,
            "{name}"
        );
    }
    let bunny = load(&dir.join("bun_zipper.ply")).unwrap().mesh.info();
    assert_eq!(
        (bunny.boundary_edges, bunny.unreferenced_vertices),
        (223, 1_113)
    );
    let abc = load(&dir.join("abc_00000002_1ffb81a71e5b402e966b9341_trimesh_001.stl"))
        .unwrap()
        .mesh
        .info();
    assert_eq!(abc.nonmanifold_edges, 257);
}

/// Where the Dragon's load time goes: reading, inflating, parsing (printed, never asserted).
#[test]
fn dragon_time_breakdown() {
    use std::io::Read;
    let Some(dir) = meshes_dir() else { return };
    let t = Instant::now();
    let gz = std::fs::read(dir.join("dragon_vrip.ply.gz")).unwrap();
    let read = t.elapsed();
    let t = Instant::now();
    let mut ply = Vec::new();
    flate2::read::MultiGzDecoder::new(&gz[..])
        .read_to_end(&mut ply)
        .unwrap();
    let inflate = t.elapsed();
    let t = Instant::now();
    let l = depthray::io::load_bytes(std::path::Path::new("dragon_vrip.ply"), &ply).unwrap();
    let parse = t.elapsed();
    assert_eq!(l.mesh.num_triangles(), 871_414);
    println!(
        "dragon: read {:.1} ms, inflate {:.1} ms ({} MB), parse {:.1} ms",
        read.as_secs_f64() * 1e3,
        inflate.as_secs_f64() * 1e3,
        ply.len() / 1_000_000,
        parse.as_secs_f64() * 1e3
    );
}
