//! `sherd render` end to end: figures of finds recorded in the catalogue, true scale in the
//! file, byte-identical output for any number of threads, vector output, clear errors, and
//! every style on the sample vessels and the real scans.

mod common;
use common::{ok_json, read_png, repo, run, sample_archive, shared_data, sherd};

use std::path::Path;

use serde_json::Value;

/// `sherd render SCAN --units mm EXTRA... -o OUT --json` in `cwd`.
fn render_file(scan: &Path, extra: &[&str], out: &Path, cwd: &Path) -> Value {
    let mut args = vec!["render", scan.to_str().unwrap(), "--units", "mm"];
    args.extend_from_slice(extra);
    args.extend(["-o", out.to_str().unwrap(), "--json"]);
    ok_json(&args, cwd)
}

#[test]
fn a_find_is_drawn_under_figures_and_recorded() {
    let dir = sample_archive();
    let v = ok_json(
        &[
            "render",
            "KBS-G3-1",
            "--style",
            "composite",
            "--px-per-mm",
            "4",
            "--json",
        ],
        dir.path(),
    );
    let file = v["file"].as_str().unwrap();
    assert!(file.starts_with("figures/"), "{file}");
    let path = dir.path().join(file);
    let (grey, w, h, ppm, color) = read_png(&path);
    assert_eq!(
        (w as u64, h as u64),
        (
            v["width_px"].as_u64().unwrap(),
            v["height_px"].as_u64().unwrap()
        )
    );
    assert_eq!(ppm, Some(4000), "pHYs must record 4 px/mm");
    assert_eq!(color, png::ColorType::Grayscale);
    assert!(grey.iter().any(|&g| g < 40), "silhouette lines are black");
    assert!(
        grey.iter().filter(|&&g| g == 255).count() > grey.len() / 20,
        "white paper"
    );
    let bytes = std::fs::read(&path).unwrap();
    let sha = sherd::pipeline::sha256_hex(&bytes);
    assert_eq!(v["sha256"].as_str().unwrap(), sha);

    // the catalogue lists it with its provenance; rendering measured the find first
    let show = ok_json(&["show", "KBS-G3-1", "--json"], dir.path());
    let figs = show["figures"].as_array().unwrap();
    assert_eq!(figs.len(), 1, "{show}");
    assert_eq!(figs[0]["file"], file);
    assert_eq!(figs[0]["sha256"], sha.as_str());
    assert_eq!(figs[0]["style"], "composite");
    assert!((figs[0]["px_per_mm"].as_f64().unwrap() - 4.0).abs() < 1e-12);
    let p = &figs[0]["parameters"];
    assert_eq!(p["method"], "sherd.render/1");
    assert_eq!(p["frame"]["kind"], "vessel");
    assert!(p["input_sha256"].as_str().unwrap().len() == 64);
    assert!(
        show["measurements"]
            .as_array()
            .is_some_and(|m| !m.is_empty()),
        "{show}"
    );

    // the same figure again: the same file, one row
    let again = ok_json(
        &["render", "KBS-G3-1", "--px-per-mm", "4", "--json"],
        dir.path(),
    );
    assert_eq!(again["file"], v["file"]);
    assert_eq!(again["sha256"], v["sha256"]);
    let show = ok_json(&["show", "KBS-G3-1", "--json"], dir.path());
    assert_eq!(show["figures"].as_array().unwrap().len(), 1);
}

#[test]
fn output_is_identical_for_any_number_of_threads() {
    let scan = repo().join("sample-archive/source/KBS-G5-1.ply");
    let dir = tempfile::tempdir().unwrap();
    for style in ["composite", "exaggerated", "occlusion", "stipple"] {
        let mut files = Vec::new();
        for threads in ["1", "2", "3"] {
            let out = dir.path().join(format!("{style}-{threads}.png"));
            let o = sherd()
                .args([
                    "render",
                    scan.to_str().unwrap(),
                    "--units",
                    "mm",
                    "--style",
                    style,
                    "--px-per-mm",
                    "2",
                    "-o",
                    out.to_str().unwrap(),
                ])
                .env("RAYON_NUM_THREADS", threads)
                .output()
                .unwrap();
            assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
            files.push(std::fs::read(&out).unwrap());
        }
        assert!(
            files[0] == files[1] && files[1] == files[2],
            "{style} differs"
        );
    }
}

#[test]
fn print_scale_and_vector_output() {
    let scan = repo().join("sample-archive/source/KBS-G14-1.ply");
    let dir = tempfile::tempdir().unwrap();
    let png_out = dir.path().join("half.png");
    let v = render_file(
        &scan,
        &[
            "--style",
            "cartoon",
            "--scale",
            "1:2",
            "--dpi",
            "150",
            "--background",
            "transparent",
        ],
        &png_out,
        dir.path(),
    );
    let ppm = v["px_per_mm"].as_f64().unwrap();
    assert!((ppm - 150.0 / 25.4 / 2.0).abs() < 1e-12);
    let (_, _, _, phys, color) = read_png(&png_out);
    assert_eq!(phys, Some(5906), "150 dpi = 5905.5 px/m");
    assert_eq!(color, png::ColorType::GrayscaleAlpha);

    let svg_out = dir.path().join("stipple.svg");
    let v = render_file(
        &scan,
        &["--style", "stipple", "--px-per-mm", "3"],
        &svg_out,
        dir.path(),
    );
    let svg = std::fs::read_to_string(&svg_out).unwrap();
    let w_mm = v["width_px"].as_f64().unwrap() / 3.0;
    assert!(
        svg.contains(&format!("width=\"{}mm\"", trim(w_mm))),
        "true size in mm"
    );
    assert!(svg.matches("<circle").count() > 500, "stipples");
    assert!(
        svg.contains("clip-path=\"url(#object)\""),
        "outline inside the object"
    );
    assert!(svg.contains("sherd.render/1"), "provenance in the file");

    let bilevel = dir.path().join("bw.png");
    render_file(
        &scan,
        &["--style", "hatch", "--px-per-mm", "3", "--bilevel"],
        &bilevel,
        dir.path(),
    );
    let r = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&bilevel).unwrap(),
    ))
    .read_info()
    .unwrap();
    assert_eq!(r.info().bit_depth, png::BitDepth::One);
}

fn trim(v: f64) -> String {
    let mut s = format!("{v:.4}");
    while s.ends_with('0') {
        s.pop();
    }
    if s.ends_with('.') {
        s.pop();
    }
    s
}

#[test]
fn bad_requests_get_one_clear_message() {
    let scan = repo().join("sample-archive/source/KBS-G14-1.ply");
    let dir = tempfile::tempdir().unwrap();
    let s = scan.to_str().unwrap();
    let out = dir.path().join("x.png");
    let o = out.to_str().unwrap();
    for (args, expect) in [
        (
            vec!["render", s, "--style", "watercolour", "-o", o],
            "unknown style",
        ),
        (
            vec!["render", s, "--view", "diagonal", "-o", o],
            "unknown view",
        ),
        (vec!["render", s, "--scale", "2", "-o", o], "1:N"),
        (vec!["render", s, "-o", "x.jpg"], ".png or .svg"),
        (vec!["render", s], "-o OUT.png"),
        (
            vec!["render", s, "--px-per-mm", "1000", "-o", o],
            "px a side",
        ),
        (
            vec!["render", s, "--silhouette-mm=-1", "-o", o],
            "silhouette",
        ),
        (
            vec!["render", "NO-SUCH-FIND"],
            "neither a scan file nor a find",
        ),
    ] {
        let r = run(&args, dir.path());
        assert!(!r.status.success(), "{args:?} should fail");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(expect), "{args:?}: {err}");
        let errors = err
            .lines()
            .filter(|l| l.starts_with("sherd: error"))
            .count();
        assert_eq!(errors, 1, "{args:?}: one message: {err}");
    }
    assert!(!out.exists());
    // the original is never overwritten
    let copy = dir.path().join("scan.png");
    std::fs::copy(&scan, &copy).unwrap();
    let r = run(
        &[
            "render",
            copy.to_str().unwrap(),
            "--units",
            "mm",
            "-o",
            copy.to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(!r.status.success());
}

/// Every style on a sample vessel: each gives a figure that covers the object and has tone.
#[test]
fn every_style_draws_the_sample_vessel() {
    let scan = repo().join("sample-archive/source/KBS-G9-3.ply");
    let dir = tempfile::tempdir().unwrap();
    let mut sizes = Vec::new();
    for style in sherd::render::figure::STYLES {
        let out = dir.path().join(format!("{}.png", style.name()));
        let v = render_file(
            &scan,
            &["--style", style.name(), "--px-per-mm", "2"],
            &out,
            dir.path(),
        );
        let (grey, w, h, _, _) = read_png(&out);
        sizes.push((w, h));
        let object = grey.iter().filter(|&&g| g < 255).count();
        assert!(
            object > grey.len() / 5,
            "{}: the object is drawn",
            style.name()
        );
        let mean = grey.iter().map(|&g| g as f64).sum::<f64>() / grey.len() as f64;
        assert!(
            mean > 60.0 && mean < 250.0,
            "{}: mean tone {mean}",
            style.name()
        );
        assert_eq!(v["frame"]["kind"], "vessel");
    }
    assert!(
        sizes.windows(2).all(|p| p[0] == p[1]),
        "the same extent in every style"
    );
}

/// The real scans: the bowl in its vessel frame, the busts and the skull in their own frames
/// (y up), the mask from glTF.
#[test]
fn real_scans_render_in_the_right_frame() {
    let Some(data) = shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ("vessels_gso/red_bowl.obj", "vessel", "m"),
        ("artefacts/odedstein/nefertiti-lowres.obj", "scan", "mm"),
        ("artefacts/odedstein/skull_low_resolution.obj", "scan", "mm"),
        (
            "artefacts/mask_bali_glTF/mask-gltf-2.0_separated-valid.gltf",
            "scan",
            "m",
        ),
    ];
    for (file, frame, units) in cases {
        let path = data.join(file);
        let out = dir.path().join("f.png");
        let v = ok_json(
            &[
                "render",
                path.to_str().unwrap(),
                "--units",
                units,
                "--style",
                "composite",
                "--px-per-mm",
                "1",
                "-o",
                out.to_str().unwrap(),
                "--json",
            ],
            dir.path(),
        );
        assert_eq!(v["frame"]["kind"], frame, "{file}");
        let (grey, w, h, _, _) = read_png(&out);
        let covered = grey.iter().filter(|&&g| g < 255).count();
        assert!(covered > (w * h) as usize / 10, "{file}: drawn");
        if frame == "vessel" {
            // a bowl seen from the front is wider than tall
            assert!(w > h, "{file}: {w} × {h}");
        } else {
            // busts, a skull and a mask stand upright
            assert!(h as f64 > 0.8 * w as f64, "{file}: {w} × {h}");
        }
    }
}
