//! Round trips of every output writer through an independent reader (numpy bytes, png, exr).

use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use depthray::camera::{Camera, Pose};
use depthray::geom::DVec3;
use depthray::output::{
    read_cameras_json, read_npy, write_atomic, write_cameras_json, write_depth_npy,
    write_depth_stack_npy, write_exr, write_npy, write_png16, write_preview,
    write_triangle_ids_npy, write_view, NpyArray, OutputFormat, PngEncoding,
};
use depthray::{DepthImage, DepthKind};

/// A fresh, empty directory for one test, removed when the test ends.
struct TestDir(PathBuf);

impl std::ops::Deref for TestDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TestDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn test_dir(name: &str) -> TestDir {
    let d = std::env::temp_dir().join(format!("depthray-output-{}-{name}", std::process::id()));
    let _ = fs::remove_dir_all(&d);
    fs::create_dir_all(&d).unwrap();
    TestDir(d)
}

fn dir_entries(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// A `w x h` image with a depth ramp, misses on the diagonal.
fn ramp_image(w: u32, h: u32, kind: DepthKind) -> DepthImage {
    let mut im = DepthImage::empty(w, h, kind);
    for v in 0..h {
        for u in 0..w {
            let i = (v * w + u) as usize;
            if u != v {
                im.depth[i] = 1.0 + 0.37 * u as f32 + 0.011 * (v * v) as f32;
                im.triangle_id[i] = i as i32;
            }
        }
    }
    im
}

fn camera(w: u32, h: u32) -> Camera {
    let pose = Pose::look_at(
        DVec3::new(0.3, -2.0, 5.0),
        DVec3::default(),
        DVec3::new(0.0, 1.0, 0.0),
    )
    .unwrap();
    Camera::perspective_fov(w, h, 40.0, pose).unwrap()
}

// ---------------------------------------------------------------- npy

/// `numpy.save(f, np.array([[0, 1.5, inf], [-2, 3.25, 1e-3]], dtype='<f4'))` with NumPy 2.4.
const NUMPY_F32_2X3: &[u8] = b"\x93NUMPY\x01\x00v\x00{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }                                                          \x0a\x00\x00\x00\x00\x00\x00\xc0?\x00\x00\x80\x7f\x00\x00\x00\xc0\x00\x00P@o\x12\x83:";

/// `numpy.save` of `[[[0, 1, -1], [2, -1, 7]], [[-1, -1, -1], [3, 4, 5]]]` as `<i4`, NumPy 2.4.
const NUMPY_I32_2X2X3: &[u8] = b"\x93NUMPY\x01\x00v\x00{'descr': '<i4', 'fortran_order': False, 'shape': (2, 2, 3), }                                                       \x0a\x00\x00\x00\x00\x01\x00\x00\x00\xff\xff\xff\xff\x02\x00\x00\x00\xff\xff\xff\xff\x07\x00\x00\x00\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\xff\x03\x00\x00\x00\x04\x00\x00\x00\x05\x00\x00\x00";

/// The header `numpy.save` writes for `np.zeros(1234567, '<f4')`, NumPy 2.4.
const NUMPY_F32_1D_HEADER: &[u8] = b"\x93NUMPY\x01\x00v\x00{'descr': '<f4', 'fortran_order': False, 'shape': (1234567,), }                                                      \x0a";

#[test]
fn npy_bytes_match_numpy() {
    let dir = test_dir("npy");
    let p = dir.join("a.npy");
    write_npy(&p, &[2, 3], &[0.0f32, 1.5, f32::INFINITY, -2.0, 3.25, 1e-3]).unwrap();
    assert_eq!(fs::read(&p).unwrap(), NUMPY_F32_2X3);

    let ids = [0, 1, -1, 2, -1, 7, -1, -1, -1, 3, 4, 5];
    write_npy(&p, &[2, 2, 3], &ids).unwrap();
    assert_eq!(fs::read(&p).unwrap(), NUMPY_I32_2X2X3);

    assert_eq!(
        depthray::output::npy::npy_header("<f4", &[1234567]),
        NUMPY_F32_1D_HEADER
    );

    assert!(
        write_npy(&p, &[2, 2], &[1.0f32; 3]).is_err(),
        "shape must match the data"
    );
    assert_eq!(dir_entries(&dir), ["a.npy"]);
}

#[test]
fn npy_depth_ids_and_stack_round_trip() {
    let dir = test_dir("npy-rt");
    let a = ramp_image(5, 3, DepthKind::Z);
    let mut b = ramp_image(5, 3, DepthKind::Z);
    b.depth.iter_mut().for_each(|d| *d *= 2.0);

    write_depth_npy(&dir.join("a.npy"), &a).unwrap();
    let back: NpyArray<f32> = read_npy(&dir.join("a.npy")).unwrap();
    assert_eq!(back.shape, [3, 5]);
    assert_eq!(back.data, a.depth);
    assert!(back.data[0].is_infinite());

    write_triangle_ids_npy(&dir.join("a_ids.npy"), &a).unwrap();
    let ids: NpyArray<i32> = read_npy(&dir.join("a_ids.npy")).unwrap();
    assert_eq!((ids.shape, ids.data), (vec![3, 5], a.triangle_id.clone()));
    assert!(
        read_npy::<f32>(&dir.join("a_ids.npy")).is_err(),
        "dtype is checked"
    );

    write_depth_stack_npy(&dir.join("s.npy"), &[&a, &b]).unwrap();
    let s: NpyArray<f32> = read_npy(&dir.join("s.npy")).unwrap();
    assert_eq!(s.shape, [2, 3, 5]);
    assert_eq!(s.data, [a.depth.clone(), b.depth.clone()].concat());

    let other = ramp_image(4, 3, DepthKind::Z);
    assert!(write_depth_stack_npy(&dir.join("bad.npy"), &[&a, &other]).is_err());
    assert!(!dir.join("bad.npy").exists());
}

// ---------------------------------------------------------------- png16

fn read_png16(path: &Path) -> (u32, u32, Vec<u16>) {
    let dec = png::Decoder::new(io::BufReader::new(fs::File::open(path).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Grayscale);
    assert_eq!(info.bit_depth, png::BitDepth::Sixteen);
    let values = buf[..info.buffer_size()]
        .chunks_exact(2)
        .map(|c| u16::from_be_bytes([c[0], c[1]]));
    (info.width, info.height, values.collect())
}

fn check_png16_decodes(image: &DepthImage, values: &[u16], enc: &PngEncoding) {
    for (i, (&d, &v)) in image.depth.iter().zip(values).enumerate() {
        if d.is_finite() {
            assert_ne!(v, 0, "pixel {i}: a hit must not read as a miss");
            let back = v as f64 / enc.scale + enc.offset;
            let err = (back - d as f64).abs();
            assert!(
                err <= 0.5 / enc.scale + 1e-9 * d.abs() as f64,
                "pixel {i}: {d} -> {v} -> {back}"
            );
        } else {
            assert_eq!(v, 0, "pixel {i}: a miss must be 0");
        }
    }
}

#[test]
fn png16_fitted_round_trip() {
    let dir = test_dir("png16");
    let im = ramp_image(17, 9, DepthKind::Z);
    let p = dir.join("v.png");
    let enc = write_png16(&p, &im, None).unwrap();
    assert_eq!(enc.clamped, 0);
    let (w, h, values) = read_png16(&p);
    assert_eq!((w, h), (17, 9));
    check_png16_decodes(&im, &values, &enc);
    assert_eq!(
        values.iter().filter(|&&v| v > 0).min(),
        Some(&1),
        "dmin -> 1"
    );
    assert_eq!(values.iter().max(), Some(&65535), "dmax -> 65535");
    assert_eq!(
        values.iter().filter(|&&v| v == 0).count(),
        9,
        "the 9 diagonal misses"
    );
}

#[test]
fn png16_fixed_scale_clamps_and_counts() {
    let dir = test_dir("png16-fixed");
    let mut im = ramp_image(6, 4, DepthKind::Z); // depths within [1, ~4.3]: in range at 1000/unit
    im.depth[1] = 0.0002; // 0.2 mm -> rounds to 0 -> clamped to 1
    im.depth[2] = 70.0; // 70 m -> 70000 -> clamped to 65535
    im.depth[3] = -1.0; // behind -> clamped to 1
    let p = dir.join("v.png");
    let enc = write_png16(&p, &im, Some(1000.0)).unwrap();
    assert_eq!((enc.scale, enc.offset, enc.clamped), (1000.0, 0.0, 3));
    let (_, _, values) = read_png16(&p);
    assert_eq!(&values[1..4], &[1, 65535, 1]);
    let mut unclamped = im.clone();
    for i in 1..4 {
        unclamped.depth[i] = f32::INFINITY;
    }
    let mut vals = values.clone();
    vals[1..4].fill(0);
    check_png16_decodes(&unclamped, &vals, &enc);
    assert!(write_png16(&dir.join("bad.png"), &im, Some(-1.0)).is_err());
    assert!(!dir.join("bad.png").exists());
}

#[test]
fn png16_flat_and_empty_views() {
    let dir = test_dir("png16-flat");
    let mut flat = DepthImage::empty(3, 2, DepthKind::Z);
    flat.depth[4] = 2.5;
    let enc = write_png16(&dir.join("f.png"), &flat, None).unwrap();
    let (_, _, values) = read_png16(&dir.join("f.png"));
    assert_eq!(values, [0, 0, 0, 0, 1, 0]);
    check_png16_decodes(&flat, &values, &enc);

    let empty = DepthImage::empty(3, 2, DepthKind::Z);
    let enc = write_png16(&dir.join("e.png"), &empty, None).unwrap();
    assert_eq!((enc.scale, enc.offset), (1.0, 0.0));
    assert_eq!(read_png16(&dir.join("e.png")).2, [0; 6]);
}

// ---------------------------------------------------------------- exr

#[test]
fn exr_round_trip_through_exr_crate() {
    use exr::prelude::*;
    let dir = test_dir("exr");
    let mut im = ramp_image(13, 7, DepthKind::Distance);
    im.depth[5] = f32::MIN_POSITIVE;
    im.depth[6] = 1e30;
    let p = dir.join("v.exr");
    write_exr(&p, &im).unwrap();

    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .pedantic()
        .from_file(&p)
        .unwrap();
    let layer = &image.layer_data;
    assert_eq!((layer.size.x(), layer.size.y()), (13, 7));
    assert_eq!(layer.encoding.compression, Compression::Uncompressed);
    assert_eq!(layer.channel_data.list.len(), 1);
    let ch = &layer.channel_data.list[0];
    assert!(ch.name.eq("Z"), "channel is {}", ch.name);
    let FlatSamples::F32(samples) = &ch.sample_data else {
        panic!("not f32: {:?}", ch.sample_data)
    };
    assert_eq!(samples.len(), im.depth.len());
    for (i, (a, b)) in samples.iter().zip(&im.depth).enumerate() {
        assert_eq!(a.to_bits(), b.to_bits(), "pixel {i}");
    }
    assert!(samples[0] == f32::INFINITY, "miss stays +inf");

    // A 1x1 image is the smallest valid one.
    let mut one = DepthImage::empty(1, 1, DepthKind::Z);
    one.depth[0] = 3.0;
    write_exr(&dir.join("one.exr"), &one).unwrap();
    let back = read_first_flat_layer_from_file(dir.join("one.exr")).unwrap();
    let FlatSamples::F32(s) = &back.layer_data.channel_data.list[0].sample_data else {
        panic!()
    };
    assert_eq!(s, &[3.0]);
}

// ---------------------------------------------------------------- preview

#[test]
fn preview_misses_black_near_bright() {
    let dir = test_dir("preview");
    let im = ramp_image(11, 6, DepthKind::Z);
    let p = dir.join("v_preview.png");
    write_preview(&p, &im).unwrap();
    let dec = png::Decoder::new(io::BufReader::new(fs::File::open(&p).unwrap()));
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(
        (info.color_type, info.bit_depth),
        (png::ColorType::Rgb, png::BitDepth::Eight)
    );
    assert_eq!((info.width, info.height), (11, 6));
    let px: Vec<[u8; 3]> = buf[..info.buffer_size()]
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let luma = |c: [u8; 3]| 0.2126 * c[0] as f64 + 0.7152 * c[1] as f64 + 0.0722 * c[2] as f64;

    let finite = |i: &usize| im.depth[*i].is_finite();
    let by_depth = |a: &usize, b: &usize| im.depth[*a].total_cmp(&im.depth[*b]);
    let near = (0..px.len()).filter(finite).min_by(by_depth).unwrap();
    let far = (0..px.len()).filter(finite).max_by(by_depth).unwrap();
    assert!(
        luma(px[near]) > luma(px[far]) + 100.0,
        "near {:?} far {:?}",
        px[near],
        px[far]
    );
    for (i, c) in px.iter().enumerate() {
        if finite(&i) {
            assert_ne!(*c, [0, 0, 0], "pixel {i}: hits are never black");
        } else {
            assert_eq!(*c, [0, 0, 0], "pixel {i}: misses are black");
        }
    }
}

// ---------------------------------------------------------------- cameras.json

#[test]
fn cameras_json_round_trip() {
    let dir = test_dir("cameras");
    let pose = Pose::look_at(
        DVec3::new(1.0, 0.5, -3.0),
        DVec3::new(0.1, 0.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    )
    .unwrap();
    let ortho = Camera::orthographic(64, 48, -1.1, 1.3, -0.7, 0.9, pose).unwrap();
    let persp = camera(32, 24);

    let im = ramp_image(32, 24, DepthKind::Distance);
    let formats = OutputFormat::parse("npy,png16,exr,preview").unwrap();
    let front = write_view(&dir, "front", &im, &persp, &formats, None, true).unwrap();
    let side_im = ramp_image(64, 48, DepthKind::Z);
    let side = write_view(
        &dir,
        "side",
        &side_im,
        &ortho,
        &[OutputFormat::Npy],
        None,
        false,
    )
    .unwrap();
    assert_eq!(
        dir_entries(&dir),
        [
            "front.exr",
            "front.npy",
            "front.png",
            "front_ids.npy",
            "front_preview.png",
            "side.npy"
        ]
    );
    assert_eq!(front.files.png16.as_deref(), Some("front.png"));
    assert_eq!(front.files.triangle_ids.as_deref(), Some("front_ids.npy"));
    assert!(front.png16.is_some() && side.png16.is_none());
    assert_eq!(front.depth_kind, DepthKind::Distance);

    let path = dir.join("cameras.json");
    let views = vec![front, side];
    write_cameras_json(&path, &views).unwrap();
    let back = read_cameras_json(&path).unwrap();
    assert_eq!(back, views, "bit-exact round trip");

    let json: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
    let v0 = &json["views"][0];
    assert_eq!(v0["index"], 0);
    assert_eq!(json["views"][1]["index"], 1);
    assert_eq!(v0["projection"], "perspective");
    assert_eq!(v0["depth_kind"], "distance");
    assert_eq!(v0["K"][2], serde_json::json!([0.0, 0.0, 1.0]));
    assert_eq!(
        v0["world_from_camera"][3],
        serde_json::json!([0.0, 0.0, 0.0, 1.0])
    );
    assert_eq!(v0["files"]["npy"], "front.npy");
    assert!(v0["png16_scale"].is_f64() && v0["png16_offset"].is_f64());
    assert!(json["views"][1].get("png16_scale").is_none());
    assert!(json["conventions"]["back_projection"]
        .as_str()
        .unwrap()
        .contains("world_from_camera"));
    assert!(json["depthray_version"].is_string());

    // Back-project a pixel with the file's numbers alone, as a user would.
    let (u, v) = (7u32, 5u32);
    let k = &v0["K"];
    let f = |x: &serde_json::Value| x.as_f64().unwrap();
    let (fx, fy, cx, cy) = (f(&k[0][0]), f(&k[1][1]), f(&k[0][2]), f(&k[1][2]));
    let (xn, yn) = ((u as f64 + 0.5 - cx) / fx, (v as f64 + 0.5 - cy) / fy);
    let dist = im.depth[(v * 32 + u) as usize] as f64;
    let z = dist / (xn * xn + yn * yn + 1.0).sqrt();
    let pc = [xn * z, yn * z, z, 1.0];
    let m = &v0["world_from_camera"];
    let pw: Vec<f64> = (0..3)
        .map(|r| (0..4).map(|c| f(&m[r][c]) * pc[c]).sum())
        .collect();
    let expect = persp.unproject(u, v, z);
    assert!((pw[0] - expect.x).abs() + (pw[1] - expect.y).abs() + (pw[2] - expect.z).abs() < 1e-9);

    // Duplicate names are refused and leave the old file alone.
    let dup = vec![views[0].clone(), views[0].clone()];
    assert!(write_cameras_json(&path, &dup).is_err());
    assert_eq!(read_cameras_json(&path).unwrap(), views);

    // A bad camera in the file is reported with the path.
    let text = fs::read_to_string(&path)
        .unwrap()
        .replacen("\"perspective\"", "\"fisheye\"", 1);
    fs::write(dir.join("bad.json"), text).unwrap();
    let e = read_cameras_json(&dir.join("bad.json"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("bad.json") && e.contains("fisheye"), "{e}");
}

#[test]
fn write_view_rejects_mismatched_camera() {
    let dir = test_dir("mismatch");
    let im = ramp_image(8, 8, DepthKind::Z);
    assert!(write_view(
        &dir,
        "v",
        &im,
        &camera(16, 8),
        &[OutputFormat::Npy],
        None,
        false
    )
    .is_err());
    assert!(write_view(
        &dir,
        "a/b",
        &im,
        &camera(8, 8),
        &[OutputFormat::Npy],
        None,
        false
    )
    .is_err());
    assert!(dir_entries(&dir).is_empty());
}

// ---------------------------------------------------------------- atomic writes

#[test]
fn atomic_success_leaves_no_temp_file() {
    let dir = test_dir("atomic-ok");
    let p = dir.join("x.bin");
    write_atomic(&p, |w| w.write_all(b"first")).unwrap();
    write_atomic(&p, |w| w.write_all(b"second")).unwrap();
    assert_eq!(fs::read(&p).unwrap(), b"second");
    assert_eq!(dir_entries(&dir), ["x.bin"]);
}

#[test]
fn atomic_failure_leaves_no_file() {
    let dir = test_dir("atomic-fail");
    let p = dir.join("x.bin");
    let e = write_atomic(&p, |w| {
        w.write_all(&[7u8; 100_000])?; // more than the buffer: part of it reaches the temp file
        Err(io::Error::other("disk on fire"))
    })
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("x.bin") && msg.contains("disk on fire"),
        "{msg}"
    );
    assert!(matches!(e, depthray::Error::Output { ref path, .. } if path == &p));
    assert!(
        dir_entries(&dir).is_empty(),
        "no final file and no temp file: {:?}",
        dir_entries(&dir)
    );

    // A failed rewrite keeps the old content.
    write_atomic(&p, |w| w.write_all(b"old")).unwrap();
    assert!(write_atomic(&p, |_| Err(io::Error::other("no"))).is_err());
    assert_eq!(fs::read(&p).unwrap(), b"old");
    assert_eq!(dir_entries(&dir), ["x.bin"]);

    // A panicking callback does not leave its temp file behind either.
    let p2 = dir.join("y.bin");
    let r = std::panic::catch_unwind(|| {
        let _ = write_atomic(&p2, |w| {
            w.write_all(&[1u8; 100_000])?;
            panic!("callback panicked")
        });
    });
    assert!(r.is_err());
    assert_eq!(dir_entries(&dir), ["x.bin"]);
}

#[test]
fn atomic_missing_directory_is_a_clear_error() {
    let dir = test_dir("atomic-nodir");
    let p = dir.join("missing").join("x.npy");
    let e = write_npy(&p, &[1], &[1.0f32]).unwrap_err().to_string();
    assert!(e.contains("does not exist") && e.contains("missing"), "{e}");
}
